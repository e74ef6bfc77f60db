// The daemon end to end on loopback: submit -> events -> outputs equal to the one-shot bake;
// cancel, priorities, idempotency, queue limits; every error path's status, code and message;
// kill -9 and restart; SIGTERM drain; readiness.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <fstream>
#include <functional>
#include <future>
#include <iterator>
#include <limits>
#include <map>
#include <numbers>
#include <optional>
#include <regex>
#include <set>
#include <span>
#include <thread>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sqlite3.h>
#include <sys/mount.h>
#include <sys/socket.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <tuple>

#include "bake/maps.hpp"
#include "bake/spec.hpp"
#include "common/sha256.hpp"
#include "daemon_fixture.hpp"
#include "io/map_writer.hpp"
#include "png_input.hpp"
#include "raw_http.hpp"
#include "served_map.hpp"
#include "service/device_status.hpp"
#include "service/http_api.hpp"
#include "spec/spec_fields.hpp"
#include "store/sqlite_job_store.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

using test::read_events;
using test::read_file;

using test::png16_of;

const std::string kRocks = std::string(HBAKE_EXAMPLES) + "/rocks.png";

class Service : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("hbake-svc-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    daemon_.reset();
    for (const auto& m : mounts_) ::umount2(m.c_str(), MNT_DETACH);
    fs::remove_all(dir_);
  }
  // `hbaked ARGS` to the end (at most `seconds`: `timeout` exits 124 past it); exit status and
  // output.
  std::pair<int, std::string> hbaked(const std::string& args, int seconds = 60) {
    const fs::path log = dir_ / "hbaked-command.log";
    const std::string cmd = "timeout " + std::to_string(seconds) + " " + HBAKE_HBAKED + " " + args +
                            " > " + log.string() + " 2>&1";
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read_file(log)};
  }
  std::string serve_args() const {
    return "serve --listen 127.0.0.1:0 --data-dir " + (dir_ / "var").string();
  }
  test::Daemon& start(std::vector<std::string> args = {}, std::string cache = "") {
    daemon_ = std::make_unique<test::Daemon>(dir_ / "var", std::move(args), std::move(cache));
    EXPECT_TRUE(daemon_->wait_ready());
    return *daemon_;
  }
  // POST /v1/jobs with a spec and an image; returns the response.
  httplib::Result submit(const json& spec, const std::string& image,
                         const std::string& filename = "height.png",
                         const httplib::Headers& headers = {}) {
    auto c = daemon_->client();
    httplib::MultipartFormDataItems items = {{"spec", spec.dump(), "", "application/json"},
                                             {"height", image, filename, "image/png"}};
    return c.Post("/v1/jobs", headers, items);
  }
  json get_job(const std::string& id) {
    auto c = daemon_->client();
    auto r = c.Get(("/v1/jobs/" + id).c_str());
    return r && r->status == 200 ? json::parse(r->body) : json();
  }
  json wait_final(const std::string& id, double seconds = 60) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < deadline) {
      const json j = get_job(id);
      const std::string s = j.value("state", "");
      if (s == "succeeded" || s == "failed" || s == "canceled") return j;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return get_job(id);
  }
  bool wait_state(const std::string& id, const std::string& state, double seconds = 30) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < deadline) {
      if (get_job(id).value("state", "") == state) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  // A job that keeps a worker busy for seconds (384 directions: about 3 s alone on a fast 2-core
  // machine, 20 s on a slow one), cancellable chunk by chunk.
  std::string submit_blocker(int priority = 50, int directions = 384) {
    static const std::string image = png16_of(test::noise(512, 512, 4));
    auto r =
        submit({{"outputs", {"shadowed_normal"}},
                {"quality", "custom"},
                {"horizon", {{"algorithm", "march"}, {"directions", directions}, {"steps", 64}}},
                {"priority", priority}},
               image, "blocker.png");
    EXPECT_TRUE(r && r->status == 202);
    return json::parse(r->body)["id"];
  }
  void expect_error(const httplib::Result& r, int status, const std::string& code,
                    const std::string& message_part, const std::string& field = "") {
    ASSERT_TRUE(r) << "no response";
    EXPECT_EQ(r->status, status) << r->body;
    const json e = json::parse(r->body)["error"];
    EXPECT_EQ(e["code"], code) << r->body;
    EXPECT_NE(e["message"].get<std::string>().find(message_part), std::string::npos) << r->body;
    if (!field.empty()) {
      EXPECT_EQ(e.value("field", ""), field) << r->body;
    }
  }

  fs::path dir_;
  std::unique_ptr<test::Daemon> daemon_;
  std::vector<fs::path> mounts_;
};

TEST_F(Service, SubmitStreamsEventsInOrderAndOutputsMatchTheOneShotBake) {
  auto& d = start();
  const std::string blocker = submit_blocker();
  const json spec = {{"outputs", {"normal", "shadowed_normal", "ao", "bent_normal", "horizon"}},
                     {"quality", "draft"},
                     {"depth", 0.08}};
  auto r = submit(spec, read_file(kRocks), "rocks.png");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  const json job = json::parse(r->body);
  EXPECT_EQ(r->get_header_value("Location"), "/v1/jobs/" + job["id"].get<std::string>());
  EXPECT_EQ(job["state"], "queued");
  EXPECT_EQ(job["input"]["width"], 256);

  auto c = d.client();
  // Subscribe while the job is still queued behind the blocker; cancel the blocker only once
  // the stream has delivered its first event, so the job runs while we watch.
  std::vector<std::pair<std::string, json>> events;
  std::promise<void> subscribed;
  std::thread reader([&] { events = read_events(d, job["id"], [&] { subscribed.set_value(); }); });
  if (subscribed.get_future().wait_for(std::chrono::seconds(30)) != std::future_status::ready) {
    d.kill9();  // ends the stream so the reader can be joined
    reader.join();
    FAIL() << "no event within 30 s";
  }
  c.Delete(("/v1/jobs/" + blocker).c_str());
  reader.join();
  ASSERT_GE(events.size(), 3u);
  EXPECT_EQ(events.front().first, "state");
  EXPECT_EQ(events.front().second["state"], "queued");
  EXPECT_EQ(events.back().first, "state");
  EXPECT_EQ(events.back().second["state"], "succeeded");
  bool saw_running = false;
  double last = -1;
  for (const auto& [event, data] : events) {
    if (event == "state" && data["state"] == "running") saw_running = true;
    if (event == "progress") {
      EXPECT_TRUE(saw_running);
      EXPECT_GE(data["fraction"].get<double>(), last);
      last = data["fraction"];
    }
  }
  EXPECT_TRUE(saw_running);
  EXPECT_GT(last, 0.0);

  const json done = get_job(job["id"]);
  EXPECT_EQ(done["progress"]["fraction"], 1.0);
  EXPECT_EQ(done["progress"]["stage"], "done");
  ASSERT_EQ(done["outputs"].size(), 5u);
  // The same spec through `hbaked bake`: the service's files are the same pixels under the same
  // header, but for the job's id (hbake:job), which a one-shot bake has not.
  const fs::path oneshot = dir_ / "oneshot";
  fs::create_directories(oneshot);
  std::ofstream(oneshot / "spec.json") << spec.dump();
  ASSERT_EQ(std::system((std::string(HBAKE_HBAKED) + " bake " + kRocks + " -q --spec " +
                         (oneshot / "spec.json").string() + " --out " + oneshot.string())
                            .c_str()),
            0);
  for (const auto& o : done["outputs"]) {
    auto file = c.Get(o["url"].get<std::string>().c_str());
    ASSERT_TRUE(file && file->status == 200);
    EXPECT_EQ(sha256_hex(file->body), o["sha256"]);
    test::expect_served_as_baked_alone(
        file->body, read_file(oneshot / o["file"].get<std::string>()), o["file"], job["id"]);
  }
  // Offset-encoded 16-bit PNG on request.
  auto png = c.Get(
      ("/v1/jobs/" + job["id"].get<std::string>() + "/outputs/normal.exr?format=png16").c_str());
  ASSERT_TRUE(png);
  EXPECT_EQ(png->status, 200);
  EXPECT_EQ(png->body.substr(1, 3), "PNG");
}

// Every URL a job lists answers, whatever format.file it was baked to, and every map converts to
// every format on download with its values as baked (the map table's encoding, undone and
// redone): rnm stays raw, curvature keeps its k_max, the content type names the format.
TEST_F(Service, EveryListedOutputAndEveryFormatAnswers) {
  auto& d = start();
  auto c = d.client();
  for (const char* file : {"png16", "tiff16", "exr"}) {
    const json spec = {{"outputs", {"normal", "ao", "rnm", "curvature"}},
                       {"quality", "draft"},
                       {"format", {{"file", file}, {"type", "float"}}}};
    auto r = submit(spec, read_file(kRocks), "rocks.png");
    ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "no response");
    const json done = wait_final(json::parse(r->body)["id"]);
    ASSERT_EQ(done["state"], "succeeded") << done.dump();
    const std::string id = done["id"];
    ASSERT_EQ(done["outputs"].size(), 4u);
    for (const auto& o : done["outputs"]) {
      auto stored = c.Get(o["url"].get<std::string>().c_str());
      ASSERT_TRUE(stored);
      ASSERT_EQ(stored->status, 200) << file << " " << o["url"] << " " << stored->body;
      EXPECT_EQ(sha256_hex(stored->body), o["sha256"]);
      // The stored bytes' SHA-256 is their ETag: a caller holding it gets 304 and no body; a
      // range of them is answered 206 with exactly those bytes.
      const std::string etag = "\"" + o["sha256"].get<std::string>() + "\"";
      EXPECT_EQ(stored->get_header_value("ETag"), etag);
      auto again = c.Get(o["url"].get<std::string>().c_str(), {{"If-None-Match", etag}});
      ASSERT_TRUE(again);
      EXPECT_EQ(again->status, 304);
      EXPECT_TRUE(again->body.empty());
      auto part = c.Get(o["url"].get<std::string>().c_str(), {{"Range", "bytes=10-109"}});
      ASSERT_TRUE(part);
      EXPECT_EQ(part->status, 206);
      EXPECT_EQ(part->body, stored->body.substr(10, 100));
      const std::string map = o["map"];
      const MapImage baked = from_file_values(
          io::decode_map(std::as_bytes(std::span(stored->body.data(), stored->body.size())),
                         o["file"].get<std::string>()),
          find_map(map)->kind);
      for (const auto& [ext, type] : std::vector<std::pair<std::string, std::string>>{
               {".exr", "image/x-exr"}, {".png", "image/png"}, {".tif", "image/tiff"}}) {
        const std::string name = map + ext;
        auto got = c.Get(("/v1/jobs/" + id + "/outputs/" + name).c_str());
        ASSERT_TRUE(got);
        ASSERT_EQ(got->status, 200) << file << " " << name << " " << got->body;
        EXPECT_EQ(got->get_header_value("Content-Type"), type) << name;
        // A conversion's ETag names its format; the same conversion has the same one.
        const std::string got_etag = got->get_header_value("ETag");
        if (name == o["file"].get<std::string>()) {
          EXPECT_EQ(got_etag, etag);
        } else {
          EXPECT_EQ(got_etag, "\"" + o["sha256"].get<std::string>() + "-" + ext.substr(1) + "\"");
          auto cached =
              c.Get(("/v1/jobs/" + id + "/outputs/" + name).c_str(), {{"If-None-Match", got_etag}});
          ASSERT_TRUE(cached);
          EXPECT_EQ(cached->status, 304) << name;
          // Converted once and kept with the job: later requests (and their ranges) stream the
          // kept bytes, identical to the first answer.
          EXPECT_EQ(read_file(dir_ / "var" / "jobs" / id / "out" / "converted" / name), got->body)
              << name;
          auto kept = c.Get(("/v1/jobs/" + id + "/outputs/" + name).c_str());
          ASSERT_TRUE(kept);
          EXPECT_EQ(kept->status, 200);
          EXPECT_EQ(kept->body, got->body) << name;
          EXPECT_EQ(kept->get_header_value("ETag"), got_etag);
          auto kept_part =
              c.Get(("/v1/jobs/" + id + "/outputs/" + name).c_str(), {{"Range", "bytes=5-68"}});
          ASSERT_TRUE(kept_part);
          EXPECT_EQ(kept_part->status, 206);
          EXPECT_EQ(kept_part->body, got->body.substr(5, 64)) << name;
        }
        const MapImage back = from_file_values(
            io::decode_map(std::as_bytes(std::span(got->body.data(), got->body.size())), name),
            find_map(map)->kind);
        ASSERT_EQ(back.pixels.size(), baked.pixels.size()) << name;
        const double tol = (ext == ".exr" ? 1e-6 : 2.0 / 65535) * max_abs_value(baked) + 1e-7;
        for (std::size_t i = 0; i < baked.pixels.size(); i += 97)
          ASSERT_NEAR(back.pixels[i], baked.pixels[i], tol) << file << " -> " << name << " " << i;
      }
    }
    expect_error(c.Get(("/v1/jobs/" + id + "/outputs/ao.jpg").c_str()), 404, "not_found", "ao.jpg");
    expect_error(c.Get(("/v1/jobs/" + id + "/outputs/glow.exr").c_str()), 404, "not_found",
                 "glow.exr");
    expect_error(c.Get(("/v1/jobs/" + id + "/outputs/bent_normal.png").c_str()), 404, "not_found",
                 "bent_normal");
  }
}

// Invalid UTF-8 in the path once ended the process while its 404 body was serialised.
TEST_F(Service, InvalidUtf8InThePathIsA404NotACrash) {
  auto& d = start();
  auto c = d.client();
  for (const char* path : {"/%ff", "/v1/jobs/%c3%28", "/v1/jobs/%ff/outputs/ao.exr"}) {
    auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path;
    EXPECT_TRUE(json::accept(r->body)) << r->body;
  }
  auto live = c.Get("/livez");
  ASSERT_TRUE(live);
  EXPECT_EQ(live->status, 200);
}

// The upload comes back as it was sent, in any state of the job (a resubmission sends it again),
// under its file name: ASCII in filename (the rest as '_'), the name itself in filename*.
TEST_F(Service, TheUploadComesBackAsItWasSent) {
  auto& d = start({"--devices", "none"});
  const std::string bytes = read_file(kRocks);
  auto r = submit({{"outputs", {"normal"}}}, bytes, "terrain v2 ñ.png");
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "no answer");
  const json job = json::parse(r->body);
  auto c = d.client();
  auto in = c.Get("/v1/jobs/" + job["id"].get<std::string>() + "/input");
  ASSERT_TRUE(in);
  ASSERT_EQ(in->status, 200) << in->body;
  EXPECT_EQ(in->body, bytes);  // queued: the stored upload, byte for byte
  // As sent (the library's client decodes percent-escapes in header values).
  const test::Answer raw = test::exchange(
      d.port(), "GET /v1/jobs/" + job["id"].get<std::string>() +
                    "/input HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(
      raw.header("Content-Disposition"),
      "attachment; filename=\"terrain v2 __.png\"; filename*=UTF-8''terrain%20v2%20%C3%B1.png");
  const std::string etag = in->get_header_value("ETag");
  EXPECT_EQ(etag, "\"" + job["input"]["sha256"].get<std::string>() + "\"");
  auto again =
      c.Get("/v1/jobs/" + job["id"].get<std::string>() + "/input", {{"If-None-Match", etag}});
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 304);
  auto part =
      c.Get("/v1/jobs/" + job["id"].get<std::string>() + "/input", {{"Range", "bytes=0-7"}});
  ASSERT_TRUE(part);
  EXPECT_EQ(part->status, 206);
  EXPECT_EQ(part->body, bytes.substr(0, 8));
  auto none = c.Get("/v1/jobs/0000000000000000/input");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 404);
}

// A poller that sends back the job's ETag gets 304 until the job changes, then the new record
// with a new ETag; every change (claimed, progress, canceled) gives a new one.
TEST_F(Service, JobEtagAnswers304UntilTheJobChanges) {
  auto& d = start();
  const std::string running = submit_blocker();
  const std::string queued = submit_blocker();
  auto c = d.client();
  const std::string path = "/v1/jobs/" + queued;
  auto first = c.Get(path.c_str());
  ASSERT_TRUE(first && first->status == 200);
  const std::string etag = first->get_header_value("ETag");
  ASSERT_FALSE(etag.empty());
  EXPECT_EQ(etag.front(), '"');
  EXPECT_EQ(json::parse(first->body)["state"], "queued");
  for (const std::string& header : {etag, "W/" + etag, "\"x\", " + etag, std::string("*")}) {
    auto again = c.Get(path.c_str(), {{"If-None-Match", header}});
    ASSERT_TRUE(again) << header;
    EXPECT_EQ(again->status, 304) << header;
    EXPECT_TRUE(again->body.empty()) << header;
    EXPECT_EQ(again->get_header_value("ETag"), etag) << header;
  }
  auto other = c.Get(path.c_str(), {{"If-None-Match", "\"1.999999\""}});
  ASSERT_TRUE(other);
  EXPECT_EQ(other->status, 200);
  EXPECT_EQ(other->body, first->body);

  ASSERT_TRUE(c.Delete(path.c_str()));
  auto after = c.Get(path.c_str(), {{"If-None-Match", etag}});
  ASSERT_TRUE(after);
  EXPECT_EQ(after->status, 200);
  EXPECT_EQ(json::parse(after->body)["state"], "canceled");
  EXPECT_NE(after->get_header_value("ETag"), etag);

  // The running job's ETag moves with its progress, and each body is the record at that ETag.
  ASSERT_TRUE(wait_state(running, "running"));
  std::string last = c.Get(("/v1/jobs/" + running).c_str())->get_header_value("ETag");
  double fraction = -1;
  int changes = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (changes < 2 && std::chrono::steady_clock::now() < deadline) {
    auto r = c.Get(("/v1/jobs/" + running).c_str(), {{"If-None-Match", last}});
    ASSERT_TRUE(r);
    if (r->status == 200) {
      const double now = json::parse(r->body)["progress"]["fraction"];
      EXPECT_NE(r->get_header_value("ETag"), last);
      EXPECT_GE(now, fraction);
      fraction = now;
      last = r->get_header_value("ETag");
      ++changes;
    } else {
      EXPECT_EQ(r->status, 304);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(changes, 2);
  ASSERT_TRUE(c.Delete(("/v1/jobs/" + running).c_str()));
}

// POST /v1/plans takes a job's body and answers what it would run and why, baking nothing; the
// job resource carries the same plan. A high sun over a low-relief map skips the horizon stage.
TEST_F(Service, PlansExplainWithoutBakingAndJobsCarryTheirPlan) {
  auto& d = start();
  auto c = d.client();
  const std::string image = png16_of(test::bumps(64, 64));
  const json scene = {{"lights", {{{"type", "directional"}, {"elevation", {50, 90}}}}}};
  auto plan_of = [&](const json& spec) {
    httplib::MultipartFormDataItems items = {{"spec", spec.dump(), "", "application/json"},
                                             {"height", image, "bumps.png", "image/png"}};
    return c.Post("/v1/plans", items);
  };
  auto low = plan_of({{"scene", scene}, {"depth", 0.001}});
  ASSERT_TRUE(low);
  ASSERT_EQ(low->status, 200) << low->body;
  const json p = json::parse(low->body);
  bool skipped = false;
  for (const auto& st : p["stages"])
    if (st["name"] == "horizon_integrate") {
      skipped = !st["runs"].get<bool>();
      EXPECT_NE(st["reason"].get<std::string>().find("no texel can shadow"), std::string::npos)
          << st;
    }
  EXPECT_TRUE(skipped) << p.dump(2);
  EXPECT_EQ(p["effects"][0]["name"], "light_range");
  EXPECT_GT(p["seconds"].get<double>(), 0.0);
  auto bad = plan_of({{"scene", {{"lights", {{{"type", "lamp"}}}}}}});
  expect_error(bad, 422, "invalid_spec", "lamp", "scene.lights[0].type");
  // Nothing was queued or stored.
  EXPECT_EQ(json::parse(c.Get("/v1/jobs")->body)["jobs"].size(), 0u);

  auto r = submit({{"scene", scene}, {"depth", 0.001}}, image, "bumps.png");
  ASSERT_TRUE(r && r->status == 202);
  const json job = json::parse(r->body);
  EXPECT_EQ(job["plan"], p);
  const json done = wait_final(job["id"]);
  EXPECT_EQ(done["state"], "succeeded");
  EXPECT_EQ(done["plan"], p);
}

// A scene job through the service: the scene picks its maps (a sun band, two fixed suns), the
// shadow map lists one channel per fixed light, and every format of it answers.
TEST_F(Service, SceneJobBakesItsMapsAndTheShadowMapConverts) {
  auto& d = start();
  auto c = d.client();
  const json scene = {
      {"lights",
       {{{"type", "directional"}, {"elevation", {25, 70}}, {"azimuth", {90, 270}}},
        {{"type", "directional"}, {"elevation", 30}, {"azimuth", 45}},
        {{"type", "directional"}, {"elevation", 50}, {"azimuth", 200}, {"sun_radius", 1}}}}};
  auto r = submit({{"scene", scene}, {"quality", "draft"}}, read_file(kRocks), "rocks.png");
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "no response");
  const json done = wait_final(json::parse(r->body)["id"]);
  ASSERT_EQ(done["state"], "succeeded") << done.dump();
  std::vector<std::string> maps;
  for (const auto& o : done["outputs"]) maps.push_back(o["map"]);
  EXPECT_EQ(maps, (std::vector<std::string>{"shadowed_normal", "shadow"}));
  for (const char* ext : {".exr", ".png", ".tif"}) {
    auto got =
        c.Get(("/v1/jobs/" + done["id"].get<std::string>() + "/outputs/shadow" + ext).c_str());
    ASSERT_TRUE(got);
    ASSERT_EQ(got->status, 200) << ext << " " << got->body;
    const MapImage m = io::decode_map(std::as_bytes(std::span(got->body.data(), got->body.size())),
                                      std::string("shadow") + ext);
    EXPECT_EQ(m.channels(), 2) << ext;
    double lit = 0;
    for (float v : m.pixels) lit += v;
    EXPECT_GT(lit, 0.5 * m.pixels.size()) << ext;  // rocks under suns at 30 and 50 degrees
  }
}

// Interreflection with an albedo image: the 'albedo' part is stored with the job, feeds the
// bounce, enters the idempotency hash, and every way to get it wrong is refused at submission.
TEST_F(Service, AlbedoPartFeedsTheBounceAndIsCheckedAtSubmission) {
  auto& d = start();
  auto c = d.client();
  const json scene = {{"lights", {{{"type", "directional"}, {"elevation", {0, 90}}}}},
                      {"interreflection", {{"bounces", 1}, {"albedo", "map"}, {"ao", true}}}};
  const json spec = {{"scene", scene}, {"quality", "draft"}, {"format", {{"type", "float"}}}};
  const std::string rocks = read_file(kRocks);
  auto with_albedo = [&](const json& sp, const std::string& albedo,
                         const httplib::Headers& headers = {}) {
    httplib::MultipartFormDataItems items = {{"spec", sp.dump(), "", "application/json"},
                                             {"height", rocks, "rocks.png", "image/png"},
                                             {"albedo", albedo, "albedo.png", "image/png"}};
    return c.Post("/v1/jobs", headers, items);
  };
  const std::string white = png16_of(test::flat(256, 256, 1.0f));
  const std::string black = png16_of(test::flat(256, 256, 0.0f));
  std::map<std::string, std::vector<float>> ao;
  for (const auto& [name, image] : {std::pair{"white", white}, std::pair{"black", black}}) {
    auto r = with_albedo(spec, image, {{"Idempotency-Key", std::string("albedo-") + name}});
    ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "no response");
    const json job = json::parse(r->body);
    EXPECT_EQ(job["input"]["albedo"]["filename"], "albedo.png");
    const json done = wait_final(job["id"]);
    ASSERT_EQ(done["state"], "succeeded") << done.dump();
    auto got = c.Get(("/v1/jobs/" + done["id"].get<std::string>() + "/outputs/ao.exr").c_str());
    ASSERT_TRUE(got && got->status == 200);
    ao[name] =
        io::decode_map(std::as_bytes(std::span(got->body.data(), got->body.size())), "ao.exr")
            .pixels;
  }
  double gain = 0;
  for (std::size_t i = 0; i < ao["white"].size(); ++i) {
    ASSERT_GE(ao["white"][i], ao["black"][i]);
    gain += ao["white"][i] - ao["black"][i];
  }
  EXPECT_GT(gain, 0.0);  // a white surround bounces light; a black one none
  // The same key with another albedo is another request.
  expect_error(with_albedo(spec, white, {{"Idempotency-Key", "albedo-black"}}), 422,
               "idempotency_mismatch", "different request");
  // "map" without the part, the part without "map", the wrong size, values over 1.
  expect_error(submit(spec, rocks, "rocks.png"), 422, "invalid_spec", "send the albedo image",
               "scene.interreflection.albedo");
  json number = spec;
  number["scene"]["interreflection"]["albedo"] = 0.5;
  expect_error(with_albedo(number, white), 422, "invalid_spec", "albedo is not",
               "scene.interreflection.albedo");
  expect_error(with_albedo(spec, png16_of(test::flat(64, 64, 0.5f))), 422, "invalid_image",
               "the height map is 256x256", "albedo");
  expect_error(with_albedo(spec, "not an image"), 422, "invalid_image", "albedo", "albedo");
  // Nothing of the refused submissions was queued.
  auto list = c.Get("/v1/jobs?limit=100");
  ASSERT_TRUE(list && list->status == 200);
  EXPECT_EQ(json::parse(list->body)["jobs"].size(), 2u);
}

// Honest inputs (issue 30 items 2 and 6): channel auto refuses a colour image naming `channel`;
// a tiny constant map is baked with warnings in the job and its manifest; every file (stored
// and converted) carries the job, the input's name and SHA-256, and only the attributes that
// mean something for its map.
TEST_F(Service, InputsAreReadHonestlyAndEveryFileSaysWhereItCameFrom) {
  start();
  MapImage colour;
  colour.name = "albedo";
  colour.width = colour.height = 8;
  colour.channel_names = {"R", "G", "B"};
  for (int i = 0; i < 64; ++i) colour.pixels.insert(colour.pixels.end(), {0.9f, 0.5f, i / 64.0f});
  io::WriteOptions png;
  png.format = io::FileFormat::png16;
  const auto bytes = io::encode_map(colour, png);
  const std::string rgb(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  expect_error(submit({{"outputs", {"normal"}}}, rgb, "packed.png"), 422, "invalid_spec",
               "channel: auto cannot tell which channel holds the heights", "channel");
  auto chosen = submit({{"outputs", {"normal"}}, {"channel", "B"}}, rgb, "packed.png");
  ASSERT_TRUE(chosen && chosen->status == 202) << (chosen ? chosen->body : "");
  EXPECT_EQ(json::parse(chosen->body)["input"]["channel"], "B");
  EXPECT_EQ(json::parse(chosen->body)["warnings"], json::array());

  const std::string tiny = png16_of(test::flat(2, 3));
  auto r = submit({{"outputs", {"normal", "ao"}}, {"quality", "draft"}}, tiny, "tiny.png");
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "");
  const json job = json::parse(r->body);
  ASSERT_EQ(job["warnings"].size(), 2u) << r->body;
  EXPECT_NE(job["warnings"][0].get<std::string>().find("2 x 3 texels"), std::string::npos);
  EXPECT_NE(job["warnings"][1].get<std::string>().find("every height is"), std::string::npos);
  EXPECT_EQ(job["input"]["channel"], "Y");
  const json done = wait_final(job["id"]);
  ASSERT_EQ(done["state"], "succeeded") << done.dump();
  EXPECT_EQ(done["warnings"], job["warnings"]);

  auto c = daemon_->client();
  const std::string base = "/v1/jobs/" + job["id"].get<std::string>() + "/outputs/";
  auto manifest = c.Get((base + "manifest.json").c_str());
  ASSERT_TRUE(manifest && manifest->status == 200);
  const json m = json::parse(manifest->body);
  EXPECT_EQ(m["warnings"], job["warnings"]);
  EXPECT_EQ(m["job"], job["id"]);
  EXPECT_EQ(m["input"]["channel"], "Y");
  const std::string sha = sha256_hex(tiny);
  for (const char* file : {"normal.exr", "ao.exr", "normal.png", "ao.png", "ao.tif"}) {
    auto got = c.Get((base + file).c_str());
    ASSERT_TRUE(got && got->status == 200) << file;
    const MapImage map =
        io::decode_map(std::as_bytes(std::span(got->body.data(), got->body.size())), file);
    const auto& a = map.attributes;
    EXPECT_EQ(a.at("hbake:job"), job["id"].get<std::string>()) << file;
    EXPECT_EQ(a.at("hbake:input"), "tiny.png") << file;
    EXPECT_EQ(a.at("hbake:input_sha256"), sha) << file;
    EXPECT_EQ(a.at("hbake:input_channel"), "Y") << file;
    EXPECT_EQ(a.at("hbake:version"), HBAKE_VERSION) << file;
    // A converted file's spec names the format it is in; the rest is the job's.
    json spec = json::parse(a.at("hbake:spec")), want = done["spec"];
    spec["format"].erase("file");
    want["format"].erase("file");
    EXPECT_EQ(spec, want) << file;
    const bool vector = std::string(file).starts_with("normal");
    EXPECT_EQ(a.count("hbake:normal_y"), vector ? 1u : 0u) << file;
    EXPECT_EQ(a.count("hbake:encoding"), vector ? 1u : 0u) << file;
    for (const auto& [key, value] : a) EXPECT_FALSE(value.empty()) << file << " " << key;
    if (std::string(file).ends_with(".png")) {
      EXPECT_EQ(a.at("oiio:ColorSpace"), "Linear") << file;
    }
  }
}

TEST_F(Service, CancelRunningAndQueuedJobs) {
  auto& d = start();
  const std::string running = submit_blocker();
  const std::string queued = submit_blocker();
  ASSERT_TRUE(wait_state(running, "running"));
  auto c = d.client();
  auto q = c.Delete(("/v1/jobs/" + queued).c_str());
  ASSERT_TRUE(q);
  EXPECT_EQ(q->status, 200);
  EXPECT_EQ(json::parse(q->body)["state"], "canceled");  // at once

  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto t0 = std::chrono::steady_clock::now();
  auto r = c.Delete(("/v1/jobs/" + running).c_str());
  ASSERT_TRUE(r && r->status == 200);
  const json j = wait_final(running);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(j["state"], "canceled");
  EXPECT_LT(j["progress"]["fraction"].get<double>(), 1.0);
  // Only a hang guard: how soon it stops is a chunk's time (benchmarks), not a unit-test bound.
  EXPECT_LT(took, 30.0);
  // Canceling again: the job is final.
  expect_error(c.Delete(("/v1/jobs/" + running).c_str()), 409, "conflict", "already canceled");
}

TEST_F(Service, HigherPriorityRunsFirstAndFifoWithin) {
  start();
  const std::string blocker = submit_blocker();
  ASSERT_TRUE(wait_state(blocker, "running"));
  const std::string image = read_file(kRocks);
  const json base = {{"outputs", {"normal"}}};
  json low = base, high = base;
  low["priority"] = 10;
  high["priority"] = 90;
  const std::string a = json::parse(submit(low, image)->body)["id"];
  const std::string b = json::parse(submit(base, image)->body)["id"];
  const std::string c2 = json::parse(submit(high, image)->body)["id"];
  const std::string e = json::parse(submit(base, image)->body)["id"];
  auto c = daemon_->client();
  c.Delete(("/v1/jobs/" + blocker).c_str());
  std::vector<std::pair<std::string, std::string>> started;
  for (const auto& id : {a, b, c2, e}) {
    const json j = wait_final(id);
    ASSERT_EQ(j["state"], "succeeded");
    started.emplace_back(j["started_at"], id);
  }
  std::sort(started.begin(), started.end());
  EXPECT_EQ(started[0].second, c2);  // priority 90
  EXPECT_EQ(started[1].second, b);   // 50, submitted first
  EXPECT_EQ(started[2].second, e);   // 50, submitted second
  EXPECT_EQ(started[3].second, a);   // 10
}

TEST_F(Service, IdempotencyKeyBothWays) {
  start();
  const std::string image = read_file(kRocks);
  const json spec = {{"outputs", {"normal"}}};
  auto first = submit(spec, image, "rocks.png", {{"Idempotency-Key", "k-1"}});
  ASSERT_TRUE(first && first->status == 202);
  auto again = submit(spec, image, "rocks.png", {{"Idempotency-Key", "k-1"}});
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 200);
  EXPECT_EQ(json::parse(again->body)["id"], json::parse(first->body)["id"]);
  json other = spec;
  other["depth"] = 0.2;
  expect_error(submit(other, image, "rocks.png", {{"Idempotency-Key", "k-1"}}), 422,
               "idempotency_mismatch", "k-1", "Idempotency-Key");
}

TEST_F(Service, FullQueueAnswers429WithRetryAfter) {
  start({"--max-queue", "1"});
  const std::string running = submit_blocker();
  ASSERT_TRUE(wait_state(running, "running"));
  submit_blocker();  // fills the queue
  auto r = submit({{"outputs", {"normal"}}}, read_file(kRocks));
  expect_error(r, 429, "queue_full", "queue holds 1");
  EXPECT_EQ(r->get_header_value("Retry-After"), "5");
  // The queue is checked before the image is decoded: bytes that are no image still get 429
  // (422 invalid_image would mean the decode ran first).
  expect_error(submit({{"outputs", {"normal"}}}, "this is not an image at all", "notes.png"), 429,
               "queue_full", "queue holds 1");
}

// Sends raw bytes on a fresh connection and returns the status line and body.
std::pair<int, std::string> raw_request(int port, const std::string& request) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return {-1, ""};
  }
  ::send(fd, request.data(), request.size(), 0);
  std::string reply;
  char buf[4096];
  timeval tv{5, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) {
    reply.append(buf, static_cast<std::size_t>(n));
    const auto head_end = reply.find("\r\n\r\n");
    if (head_end != std::string::npos) {
      const auto cl = reply.find("Content-Length: ");
      if (cl != std::string::npos && cl < head_end) {
        const std::size_t len = std::stoul(reply.substr(cl + 16));
        if (reply.size() >= head_end + 4 + len) break;
      }
    }
  }
  ::close(fd);
  const int status = reply.size() > 12 ? std::stoi(reply.substr(9, 3)) : -1;
  const auto body = reply.find("\r\n\r\n");
  return {status, body == std::string::npos ? "" : reply.substr(body + 4)};
}

TEST_F(Service, EveryErrorPathHasItsStatusCodeAndMessage) {
  auto& d = start({"--max-upload-mb", "1", "--max-pixels", "1000000"});
  const std::string rocks = read_file(kRocks);
  auto c = d.client();

  // Spec problems.
  {
    httplib::MultipartFormDataItems items = {{"spec", "{not json", "", ""},
                                             {"height", rocks, "rocks.png", "image/png"}};
    expect_error(c.Post("/v1/jobs", items), 400, "malformed_request", "spec is not JSON", "spec");
  }
  expect_error(submit({{"colour", 1}}, rocks), 422, "invalid_spec", "unknown key", "colour");
  expect_error(submit({{"depth", "deep"}}, rocks), 422, "invalid_spec", "must be a number",
               "depth");
  expect_error(submit({{"horizon", {{"directions", 0}}}}, rocks), 422, "invalid_spec",
               "must be in [4, 4096]", "horizon.directions");
  expect_error(submit({{"device", "tpu"}}, rocks), 503, "no_device", "tpu", "device");
  // A kind this daemon lacks, without a shared store: refused, listing the devices it has.
  {
    auto listed = c.Get("/v1/devices");
    ASSERT_TRUE(listed && listed->status == 200);
    const json first = json::parse(listed->body)["devices"].at(0);
    expect_error(submit({{"device", "gpu"}}, rocks), 503, "no_device",
                 "the farm's devices: " + first["id"].get<std::string>() + " (cpu, " +
                     first["worker"].get<std::string>() + ")",
                 "device");
  }
  {
    httplib::MultipartFormDataItems items = {{"spec", "{}", "", ""}};
    expect_error(c.Post("/v1/jobs", items), 400, "malformed_request", "'height' part", "height");
  }
  expect_error(c.Post("/v1/jobs", "{}", "application/json"), 400, "malformed_request",
               "multipart/form-data");

  // Image problems.
  expect_error(submit(json::object(), "this is not an image at all", "notes.png"), 422,
               "invalid_image", "notes.png", "height");
  expect_error(submit(json::object(), rocks.substr(0, rocks.size() / 2), "half.png"), 422,
               "invalid_image", "half.png", "height");
  expect_error(submit(json::object(), png16_of(test::flat(1100, 1000))), 413, "too_large", "",
               "height");
  {
    // A PNG signature, then a chunk with an impossible length named by raw bytes: the answer
    // quotes them as printable text, never as the bytes themselves.
    const std::string corrupt =
        std::string("\x89PNG\r\n\x1a\n\xff\xf0\x00\x00\xffK\x1c\\", 16) + std::string(64, '\x1b');
    auto r = submit(json::object(), corrupt, "corrupt.png");
    expect_error(r, 422, "invalid_image",
                 R"(corrupt.png: corrupt: chunk '\xffK\x1c\' has an invalid)", "height");
    const std::string message = json::parse(r->body)["error"]["message"];
    EXPECT_TRUE(std::all_of(message.begin(), message.end(), [](char c) {
      return c >= 0x20 && c <= 0x7e;
    })) << message;
  }
  {
    MapImage m;
    m.name = "height";
    m.width = 4;
    m.height = 3;
    m.channel_names = {"Y"};
    m.pixels.assign(12, 0.5f);
    m.pixels[6] = std::numeric_limits<float>::quiet_NaN();  // x = 2, y = 1
    io::WriteOptions w;
    w.pixel_type = io::PixelType::float32;
    const auto exr = io::encode_map(m, w);
    expect_error(
        submit(json::object(), std::string(reinterpret_cast<const char*>(exr.data()), exr.size()),
               "nan.exr"),
        422, "non_finite", "(2, 1)", "height");
  }

  // Transport limits: chunked body, compressed body, oversize body.
  {
    const std::string req =
        "POST /v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n"
        "Content-Type: multipart/form-data; boundary=x\r\n\r\n5\r\nhello\r\n0\r\n\r\n";
    const auto [status, body] = raw_request(d.port(), req);
    EXPECT_EQ(status, 411) << body;
    EXPECT_EQ(json::parse(body)["error"]["code"], "length_required");
  }
  {
    httplib::Headers h = {{"Content-Encoding", "gzip"}};
    auto r = c.Post("/v1/jobs", h, "gzip-compressed bytes", "multipart/form-data; boundary=x");
    expect_error(r, 415, "unsupported_encoding", "gzip");
  }
  {
    // Refused from the header alone: the body is never read (nor sent here).
    const std::string req =
        "POST /v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 2000000\r\n"
        "Content-Type: multipart/form-data; boundary=x\r\n\r\n--x";
    const auto [status, body] = raw_request(d.port(), req);
    EXPECT_EQ(status, 413) << body;
    EXPECT_EQ(json::parse(body)["error"]["code"], "too_large");
    EXPECT_NE(body.find("limit is 1 MiB"), std::string::npos) << body;
  }

  // Resources.
  expect_error(c.Get("/v1/jobs/0000000000000000"), 404, "not_found", "no job");
  expect_error(c.Get("/v1/nothing"), 404, "not_found", "no route GET /v1/nothing");
  expect_error(c.Get("/v1/jobs?state=sleeping"), 422, "invalid_argument", "state must be");
  expect_error(c.Get("/v1/jobs?limit=0"), 422, "invalid_argument", "limit must be");
  auto ok = submit({{"outputs", {"normal"}}}, rocks);
  ASSERT_TRUE(ok && ok->status == 202);
  const std::string id = json::parse(ok->body)["id"];
  ASSERT_EQ(wait_final(id)["state"], "succeeded");
  expect_error(c.Get(("/v1/jobs/" + id + "/outputs/ao.exr").c_str()), 404, "not_found",
               "no map 'ao'");
  expect_error(c.Get(("/v1/jobs/" + id + "/outputs/normal.exr?format=jpeg").c_str()), 422,
               "invalid_argument", "format must be");
  // The daemon is still up after all of it.
  EXPECT_EQ(c.Get("/livez")->status, 200);
}

// The JSON lines (one object each) of a daemon's stderr; other lines are left out.
std::vector<json> json_lines(const std::string& text) {
  std::vector<json> out;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) nl = text.size();
    const std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    if (line.rfind("{", 0) != 0) continue;
    const json j = json::parse(line, nullptr, false);
    EXPECT_TRUE(j.is_object()) << "not a JSON object: " << line;
    if (j.is_object()) out.push_back(j);
  }
  return out;
}

TEST_F(Service, JsonLogHasALinePerDeviceAndJobEvent) {
  const fs::path log = dir_ / "hbaked.stderr";
  daemon_ = std::make_unique<test::Daemon>(
      dir_ / "var", std::vector<std::string>{"--log-format", "json"}, "", log);
  ASSERT_TRUE(daemon_->wait_ready());
  const std::string rocks = read_file(kRocks);
  auto r = submit({{"outputs", {"normal", "ao"}}}, rocks, "rocks.png");
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "no response");
  const std::string id = json::parse(r->body)["id"];
  const json job = wait_final(id);
  ASSERT_EQ(job["state"], "succeeded") << job.dump();

  // The finished line follows the record: wait for it, however slow the machine.
  std::map<std::string, json> of_job;  // event -> its line
  std::vector<json> lines;
  for (int i = 0; i < 3000 && of_job.count("finished") == 0; ++i) {
    if (i > 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    lines = json_lines(read_file(log));
    for (const json& l : lines)
      if (l.value("job", "") == id) of_job[l.value("event", "")] = l;
  }
  const std::regex iso(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z)");
  for (const json& l : lines) {
    EXPECT_TRUE(std::regex_match(l.value("time", ""), iso)) << l.dump();
    EXPECT_TRUE(l.contains("level") && l.contains("event")) << l.dump();
  }
  const auto device = std::find_if(lines.begin(), lines.end(),
                                   [](const json& l) { return l.value("event", "") == "device"; });
  ASSERT_NE(device, lines.end()) << read_file(log);
  EXPECT_FALSE(device->value("device", "").empty()) << device->dump();
  EXPECT_FALSE(device->value("name", "").empty()) << device->dump();
  EXPECT_FALSE(device->value("kind", "").empty()) << device->dump();

  ASSERT_EQ(of_job.count("accepted"), 1u) << read_file(log);
  EXPECT_EQ(of_job["accepted"]["level"], "info");
  EXPECT_EQ(of_job["accepted"]["filename"], "rocks.png");
  EXPECT_EQ(of_job["accepted"]["bytes"], rocks.size());
  EXPECT_EQ(of_job["accepted"]["outputs"], json({"normal", "ao"}));
  ASSERT_EQ(of_job.count("started"), 1u) << read_file(log);
  EXPECT_EQ(of_job["started"]["device"], job["device"]) << job.dump();
  EXPECT_EQ(of_job["started"]["attempt"], 1);
  ASSERT_EQ(of_job.count("finished"), 1u) << read_file(log);
  EXPECT_GT(of_job["finished"]["seconds"].get<double>(), 0.0);
  EXPECT_EQ(of_job["finished"]["stages"], job["stages"]);
  EXPECT_EQ(of_job.count("failed"), 0u);
}

TEST_F(Service, UnknownLogFormatOrLevelIsRefusedNamingTheFlag) {
  const auto [format_status, format_out] = hbaked(serve_args() + " --log-format xml");
  EXPECT_EQ(format_status, 2) << format_out;
  EXPECT_NE(format_out.find("--log-format is text or json, not 'xml'"), std::string::npos)
      << format_out;
  const auto [level_status, level_out] = hbaked(serve_args() + " --log-level debug");
  EXPECT_EQ(level_status, 2) << level_out;
  EXPECT_NE(level_out.find("--log-level"), std::string::npos) << level_out;
}

TEST_F(Service, ListPaginatesAndFiltersByState) {
  start();
  const std::string image = read_file(kRocks);
  std::vector<std::string> ids;
  for (int i = 0; i < 5; ++i)
    ids.push_back(json::parse(submit({{"outputs", {"normal"}}}, image)->body)["id"]);
  for (const auto& id : ids) wait_final(id);
  auto c = daemon_->client();
  auto page1 = json::parse(c.Get("/v1/jobs?limit=3&state=succeeded")->body);
  ASSERT_EQ(page1["jobs"].size(), 3u);
  EXPECT_EQ(page1["jobs"][0]["id"], ids[4]);  // newest first
  const std::string token = page1["next_page_token"];
  auto page2 =
      json::parse(c.Get(("/v1/jobs?limit=3&state=succeeded&page_token=" + token).c_str())->body);
  ASSERT_EQ(page2["jobs"].size(), 2u);
  EXPECT_EQ(page2["jobs"][1]["id"], ids[0]);
  EXPECT_TRUE(page2["next_page_token"].is_null());
  // A last page that is exactly full ends the listing: no token to an empty page.
  const auto full = json::parse(c.Get("/v1/jobs?limit=5&state=succeeded")->body);
  EXPECT_EQ(full["jobs"].size(), 5u);
  EXPECT_TRUE(full["next_page_token"].is_null()) << full["next_page_token"];
  EXPECT_FALSE(
      json::parse(c.Get("/v1/jobs?limit=4&state=succeeded")->body)["next_page_token"].is_null());
  EXPECT_EQ(json::parse(c.Get("/v1/jobs?state=failed")->body)["jobs"].size(), 0u);
}

// kill -9 while jobs run and wait; a restart on the same data dir finishes every accepted job,
// with outputs equal to an uninterrupted run's.
TEST_F(Service, KillNineLosesNoAcceptedJob) {
  auto& d = start();
  // Long enough (a few seconds) that the first job is surely mid-bake when the daemon dies, with
  // its first progress written a second in (512² finished within that second once the sweep
  // integrated 1.4x faster: 2026-12-17).
  const std::string image = png16_of(test::noise(1024, 1024, 8));
  const json spec = {{"outputs", {"shadowed_normal", "ao"}},
                     {"quality", "custom"},
                     {"horizon", {{"directions", 256}}}};
  std::vector<std::string> ids;
  for (int i = 0; i < 3; ++i) {
    auto r = submit(spec, image, "noise.png");
    ASSERT_TRUE(r && r->status == 202);
    ids.push_back(json::parse(r->body)["id"]);
  }
  // Running, with progress written (its first write comes a second into the bake).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    const json j = get_job(ids[0]);
    if (j.value("state", "") == "running" && j["progress"]["fraction"].get<double>() > 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(get_job(ids[0])["state"], "running");
  d.kill9();

  daemon_->start();
  ASSERT_TRUE(daemon_->wait_ready());
  std::vector<json> done;
  for (const auto& id : ids) {
    done.push_back(wait_final(id, 120));
    EXPECT_EQ(done.back()["state"], "succeeded") << done.back().dump();
  }
  EXPECT_GE(done[0]["attempts"].get<int>(), 2);  // it was running when the daemon died
  // Identical inputs and spec: every job's outputs are the same maps (the files differ only by
  // the job id each carries), and the same as a run nobody interrupted.
  auto fresh = submit(spec, image, "noise.png");
  done.push_back(wait_final(json::parse(fresh->body)["id"], 120));
  ASSERT_EQ(done.back()["state"], "succeeded") << done.back().dump();
  auto c = d.client();
  const auto file = [&c](const json& output) {
    auto r = c.Get(output["url"].get<std::string>().c_str());
    EXPECT_TRUE(r && r->status == 200) << output.dump();
    return r ? r->body : std::string();
  };
  for (std::size_t m = 0; m < 2; ++m)
    for (const auto& j : done)
      test::expect_same_map_but_job(file(j["outputs"][m]), file(done[0]["outputs"][m]),
                                    j["outputs"][m]["file"], j["id"], done[0]["id"]);
}

// A worker whose job was re-queued and claimed again behind its back (here by the test, through
// the same database) is refused at its next progress write: it stops and records nothing, so
// the new claim's result is the job's.
TEST_F(Service, StaleWorkerDropsAJobClaimedAgain) {
  auto& d = start();
  const std::string id = submit_blocker();
  ASSERT_TRUE(wait_state(id, "running"));
  store::SqliteJobStore store((dir_ / "var" / "jobs.sqlite").string());
  const auto theirs = store.get(id);
  ASSERT_TRUE(theirs);
  // "host/pid/device"
  EXPECT_NE(theirs->owner.find("/" + std::to_string(d.pid()) + "/" + theirs->device),
            std::string::npos)
      << theirs->owner;
  // The test's worker keeps its claim alive as a daemon's heartbeat does; without it the daemon's
  // reaper takes the claim back once its lease runs out, a race this test lost on a loaded
  // machine (issue 29).
  std::atomic<bool> done{false};
  std::thread heartbeat([&] {
    store::SqliteJobStore beats((dir_ / "var" / "jobs.sqlite").string());
    while (!done) {
      beats.heartbeat(store::worker_of("test/takeover"), json::object());
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  struct Join {
    std::atomic<bool>& done;
    std::thread& t;
    ~Join() {
      done = true;
      t.join();
    }
  } join{done, heartbeat};
  store.heartbeat(store::worker_of("test/takeover"), json::object());  // before the claim
  ASSERT_TRUE(store.requeue(id, theirs->attempts));
  const auto mine = store.claim_next("test/takeover", "test-device", "test");
  ASSERT_TRUE(mine);
  ASSERT_EQ(mine->id, id);
  EXPECT_EQ(mine->attempts, theirs->attempts + 1);

  auto c = d.client();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  bool idle = false;
  while (!idle && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const auto r = c.Get("/v1/devices");
    idle = r && r->status == 200 && json::parse(r->body)["devices"][0]["state"] == "idle";
  }
  ASSERT_TRUE(idle) << "the stale worker kept baking";
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  json j = get_job(id);
  EXPECT_EQ(j["state"], "running") << j.dump();
  EXPECT_EQ(j["attempts"], mine->attempts);
  EXPECT_EQ(j["device"], "test-device");
  EXPECT_TRUE(j["outputs"].empty());
  EXPECT_TRUE(j["finished_at"].is_null());
  EXPECT_EQ(store.get(id)->owner, "test/takeover");

  const json error = {{"code", "internal"}, {"message", "finished by the test's claim"}};
  ASSERT_TRUE(store.finish(id, mine->attempts, service::JobState::failed, json::array(),
                           json::array(), error));
  j = get_job(id);
  EXPECT_EQ(j["state"], "failed");
  EXPECT_EQ(j["error"], error);
}

TEST_F(Service, SigtermDrainsRefusingNewJobs) {
  auto& d = start({"--drain-seconds", "30"});
  // A few seconds of work: it must finish inside the drain even on a loaded machine (the full
  // blocker took 26 s alone under load, which made this test depend on the machine).
  const std::string running = submit_blocker(50, 48);
  ASSERT_TRUE(wait_state(running, "running"));
  ::kill(d.pid(), SIGTERM);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  auto r = submit({{"outputs", {"normal"}}}, read_file(kRocks));
  expect_error(r, 503, "draining", "shutting down");
  EXPECT_EQ(r->get_header_value("Retry-After"), "5");
  EXPECT_EQ(d.client().Get("/readyz")->status, 503);
  // The running job finishes, then the daemon exits cleanly.
  EXPECT_EQ(d.wait_exit(std::chrono::seconds(60)), 0);
  daemon_->start();
  ASSERT_TRUE(daemon_->wait_ready());
  EXPECT_EQ(get_job(running)["state"], "succeeded");
}

TEST_F(Service, NotReadyUntilKernelsAreBuilt) {
  // An empty kernel cache: the warm-up has to compile, which takes PoCL a second or more.
  daemon_ = std::make_unique<test::Daemon>(dir_ / "var", std::vector<std::string>{},
                                           (dir_ / "empty-cache").string());
  ASSERT_TRUE(daemon_->wait_live());
  auto c = daemon_->client();
  EXPECT_EQ(c.Get("/readyz")->status, 503);
  EXPECT_TRUE(daemon_->wait_ready());
  auto devices = json::parse(c.Get("/v1/devices")->body)["devices"];
  ASSERT_FALSE(devices.empty());
  EXPECT_EQ(devices[0]["state"], "idle");
  const std::string metrics = c.Get("/metrics")->body;
  EXPECT_NE(metrics.find("hbake_queue_depth 0"), std::string::npos);
  EXPECT_NE(metrics.find("# TYPE hbake_stage_duration_seconds histogram"), std::string::npos);
  // The front's connections: this request's own is open and in a handler.
  EXPECT_NE(metrics.find("hbake_http_connections{state=\"in_handler\"} 1"), std::string::npos)
      << metrics;
  EXPECT_NE(metrics.find("hbake_http_connections_cut_total{reason=\"per_ip\"} 0"),
            std::string::npos);
}

// A map no device of the daemon can hold is refused at submission from its header, 413 with the
// numbers, before its pixels are decoded; nothing is queued.
TEST_F(Service, AMapNoDeviceCanHoldIsRefusedAtSubmission) {
  start({"--max-pixels", std::to_string(16384 * 16384)});
  expect_error(submit({{"outputs", {"horizon"}}, {"horizon", {{"map_azimuths", 32}}}},
                      test::png16_header_only(16384)),
               413, "too_large", "16384x16384 bake of these maps needs", "height");
  auto c = daemon_->client();
  EXPECT_EQ(json::parse(c.Get("/v1/jobs")->body)["jobs"].size(), 0u);
}

// Whether this build is ASan's (clang: __has_feature; gcc: __SANITIZE_ADDRESS__).
#if defined(__SANITIZE_ADDRESS__)
#define HBAKE_TEST_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define HBAKE_TEST_UNDER_ASAN 1
#endif
#endif
#ifndef HBAKE_TEST_UNDER_ASAN
#define HBAKE_TEST_UNDER_ASAN 0
#endif

// Sets an environment variable for the daemons this test starts, and takes it back after.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    ::setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (old_)
      ::setenv(name_, old_->c_str(), 1);
    else
      ::unsetenv(name_);
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

// An OpenCL error mid-bake (injected on PoCL: cl/fault_injection.hpp) fails the attempt with the
// call and the status; with no other device the job fails with it. Three in a row quarantine the
// device: /v1/devices and /metrics say so with the last error, /readyz is not ready, and a new
// submission is refused saying why.
TEST_F(Service, ADeviceThatKeepsFailingIsQuarantinedWithItsError) {
  const ScopedEnv inject("HBAKE_INJECT_DEVICE_ERROR", "pocl:0");
  auto& d = start();
  const std::string image = png16_of(test::noise(128, 128, 9));
  for (int i = 0; i < service::kQuarantineAfter; ++i) {
    auto r = submit({{"outputs", {"normal", "ao"}}, {"quality", "draft"}}, image);
    ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "no answer");
    const json job = wait_final(json::parse(r->body)["id"], 90);
    EXPECT_EQ(job["state"], "failed") << job.dump();
    EXPECT_EQ(job["error"]["code"], "device") << job.dump();
    const std::string message = job["error"]["message"];
    EXPECT_NE(message.find("clEnqueueNDRangeKernel: CL_OUT_OF_RESOURCES (-5) while launching"),
              std::string::npos)
        << message;
    EXPECT_EQ(job["attempts"], 1) << "no other device: not re-queued";
  }
  auto c = d.client();
  json device;
  for (int i = 0; i < 100; ++i) {  // the worker counts the failure after the job's end lands
    device = json::parse(c.Get("/v1/devices")->body)["devices"][0];
    if (device["state"] == "quarantined") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_EQ(device["state"], "quarantined") << device.dump();
  EXPECT_EQ(device["failures_in_a_row"], service::kQuarantineAfter);
  EXPECT_EQ(device["failed_attempts"], service::kQuarantineAfter);
  EXPECT_NE(device["last_error"].get<std::string>().find("CL_OUT_OF_RESOURCES"), std::string::npos);
  const std::string metrics = c.Get("/metrics")->body;
  EXPECT_NE(metrics.find("hbake_device_quarantined{device=\"pocl:0\"} 1"), std::string::npos)
      << metrics;
  EXPECT_NE(metrics.find("hbake_device_failed_attempts_total{device=\"pocl:0\"} 3"),
            std::string::npos);
  auto ready = c.Get("/readyz");
  EXPECT_EQ(ready->status, 503);
  EXPECT_NE(ready->body.find("every device is quarantined"), std::string::npos) << ready->body;
  expect_error(submit({{"outputs", {"normal"}}}, image), 503, "no_device", "quarantined", "device");
}

// With a second device (Mesa's rusticl beside PoCL), a job whose attempt hits a device error goes
// back to the queue and the healthy device bakes it: every job succeeds, on rusticl, and the jobs
// PoCL took first show a second attempt.
TEST_F(Service, AJobWhoseDeviceFailsRunsOnAnotherDevice) {
#if HBAKE_TEST_UNDER_ASAN
  GTEST_SKIP() << "rusticl's llvmpipe JIT inside an ASan-built daemon is not checked here; the "
                  "release suite runs this test";
#endif
  const ScopedEnv icds("OCL_ICD_FILENAMES", "libpocl.so.2:libRusticlOpenCL.so.1");
  const ScopedEnv rusticl("RUSTICL_ENABLE", "llvmpipe");
  const ScopedEnv inject("HBAKE_INJECT_DEVICE_ERROR", "pocl:0");
  daemon_ = std::make_unique<test::Daemon>(
      dir_ / "var", std::vector<std::string>{"--devices", "pocl:0,rusticl:0"});
  ASSERT_TRUE(daemon_->wait_live());
  auto c = daemon_->client();
  bool ready = false;  // rusticl builds its kernels slowly: up to a few minutes on a loaded machine
  for (int i = 0; i < 1200 && !ready; ++i) {
    auto r = c.Get("/readyz");
    ready = r && r->status == 200;
    if (!ready) std::this_thread::sleep_for(std::chrono::milliseconds(250));
  }
  ASSERT_TRUE(ready) << "pocl:0 and rusticl:0 did not come up";
  const std::string image = png16_of(test::noise(128, 128, 5));
  std::vector<std::string> ids;
  for (int i = 0; i < 3; ++i) {
    auto r = submit({{"outputs", {"normal", "shadowed_normal", "ao"}}}, image);
    ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "no answer");
    ids.push_back(json::parse(r->body)["id"]);
  }
  int retried = 0;
  for (const auto& id : ids) {
    const json job = wait_final(id, 300);
    EXPECT_EQ(job["state"], "succeeded") << job.dump();
    EXPECT_EQ(job["device"], "rusticl:0") << job.dump();
    if (job.value("attempts", 0) > 1) ++retried;
  }
  const json devices = json::parse(c.Get("/v1/devices")->body)["devices"];
  long long pocl_failed = 0;
  for (const auto& dev : devices)
    if (dev["id"] == "pocl:0") pocl_failed = dev["failed_attempts"];
  EXPECT_GE(pocl_failed, 1) << devices.dump();
  EXPECT_EQ(retried, pocl_failed) << "each failed attempt was taken again: " << devices.dump();
}

// The hbake client against the real daemon: submit --wait --out fetches every map intact;
// watching a canceled job exits 4; an unreachable server exits 3.
TEST_F(Service, ClientSubmitsWaitsAndFetches) {
  auto& d = start();
  const std::string server = "--server http://127.0.0.1:" + std::to_string(d.port()) + " ";
  const fs::path out = dir_ / "out";
  const std::string cmd = std::string(HBAKE_CLIENT) + " " + server + "submit " + kRocks +
                          " --outputs normal,ao --quality draft --wait --out " + out.string() +
                          " > " + (dir_ / "client.log").string() + " 2>&1";
  ASSERT_EQ(WEXITSTATUS(std::system(cmd.c_str())), 0) << read_file(dir_ / "client.log");
  const json job = json::parse(read_file(out / "job.json"));
  EXPECT_EQ(job["state"], "succeeded");
  ASSERT_EQ(job["outputs"].size(), 2u);
  for (const auto& o : job["outputs"])
    EXPECT_EQ(sha256_hex(read_file(out / o["file"].get<std::string>())), o["sha256"]);

  const std::string blocker = submit_blocker();
  const std::string queued = submit_blocker();
  ASSERT_EQ(WEXITSTATUS(std::system(
                (std::string(HBAKE_CLIENT) + " " + server + "cancel " + queued + " > /dev/null")
                    .c_str())),
            0);
  EXPECT_EQ(WEXITSTATUS(std::system(
                (std::string(HBAKE_CLIENT) + " " + server + "watch " + queued + " > /dev/null 2>&1")
                    .c_str())),
            4);
  d.client().Delete(("/v1/jobs/" + blocker).c_str());
  d.kill9();
  EXPECT_EQ(WEXITSTATUS(std::system((std::string(HBAKE_CLIENT) + " " + server + "status " + queued +
                                     " > /dev/null 2>&1")
                                        .c_str())),
            3);
}

// spec "preview": true writes preview.png; the service serves it at /outputs/preview.png, the
// same bytes as the one-shot bake's.
TEST_F(Service, PreviewPngIsServedAndMatchesTheOneShot) {
  auto& d = start();
  const json spec = {{"outputs", {"normal", "shadowed_normal", "ao", "rnm"}},
                     {"quality", "draft"},
                     {"preview", true}};
  auto r = submit(spec, read_file(kRocks), "rocks.png");
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "");
  const std::string id = json::parse(r->body)["id"];
  const json done = wait_final(id);
  ASSERT_EQ(done["state"], "succeeded") << done.dump();
  auto c = d.client();
  auto png = c.Get(("/v1/jobs/" + id + "/outputs/preview.png").c_str());
  ASSERT_TRUE(png);
  ASSERT_EQ(png->status, 200) << png->body;
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(png->body.substr(1, 3), "PNG");
  const MapImage m =
      io::decode_map(std::as_bytes(std::span(png->body.data(), png->body.size())), "preview.png");
  EXPECT_EQ(m.width, 5 * 256 + 4 * 2);  // four maps and the lit render, 256 each
  EXPECT_EQ(m.height, 256);
  const fs::path oneshot = dir_ / "oneshot";
  fs::create_directories(oneshot);
  std::ofstream(oneshot / "spec.json") << spec.dump();
  ASSERT_EQ(std::system((std::string(HBAKE_HBAKED) + " bake " + kRocks + " -q --spec " +
                         (oneshot / "spec.json").string() + " --out " + oneshot.string())
                            .c_str()),
            0);
  test::expect_served_as_baked_alone(png->body, read_file(oneshot / "preview.png"), "preview.png",
                                     id);
  // A job without a preview: 404 naming the option.
  auto plain = submit({{"outputs", {"normal"}}}, read_file(kRocks), "rocks.png");
  ASSERT_TRUE(plain && plain->status == 202);
  const std::string plain_id = json::parse(plain->body)["id"];
  ASSERT_EQ(wait_final(plain_id)["state"], "succeeded");
  expect_error(c.Get(("/v1/jobs/" + plain_id + "/outputs/preview.png").c_str()), 404, "not_found",
               "preview");
}

// The web page: index.html and every module it imports (followed through `from "./x.js"`),
// each with its type, an ETag answering 304, and the Content-Security-Policy that keeps scripts
// to this origin; unknown files and other methods answer as the API does.
TEST_F(Service, WebPageAndEveryModuleItImportsAreServed) {
  auto& d = start();
  auto c = d.client();
  auto page = c.Get("/");
  ASSERT_TRUE(page);
  ASSERT_EQ(page->status, 200);
  EXPECT_EQ(page->get_header_value("Content-Type"), "text/html; charset=utf-8");
  const std::string csp = page->get_header_value("Content-Security-Policy");
  EXPECT_NE(csp.find("script-src 'self'"), std::string::npos) << csp;
  EXPECT_NE(csp.find("default-src 'none'"), std::string::npos) << csp;
  EXPECT_EQ(page->get_header_value("X-Content-Type-Options"), "nosniff");
  EXPECT_NE(page->body.find("src=\"/web/app.js\""), std::string::npos);
  auto again = c.Get("/", {{"If-None-Match", page->get_header_value("ETag")}});
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 304);
  // Follow every /web/ file the page names and every module each script imports.
  std::vector<std::string> todo = {"style.css", "app.js"}, seen;
  while (!todo.empty()) {
    const std::string f = todo.back();
    todo.pop_back();
    if (std::find(seen.begin(), seen.end(), f) != seen.end()) continue;
    seen.push_back(f);
    auto r = c.Get(("/web/" + f).c_str());
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << f;
    const bool js = f.ends_with(".js");
    EXPECT_EQ(r->get_header_value("Content-Type"),
              js ? "text/javascript; charset=utf-8" : "text/css; charset=utf-8")
        << f;
    for (std::size_t at = 0; js && (at = r->body.find("from \"./", at)) != std::string::npos;) {
      at += 8;
      todo.push_back(r->body.substr(at, r->body.find('"', at) - at));
    }
  }
  EXPECT_GE(seen.size(), 5u);  // style, app, api, viewer, png
  expect_error(c.Get("/web/missing.js"), 404, "not_found", "/web/missing.js");
  auto post = c.Post("/", "", "text/plain");
  ASSERT_TRUE(post);
  EXPECT_EQ(post->status, 405);
  EXPECT_EQ(post->get_header_value("Allow"), "GET, HEAD");
}

TEST_F(Service, PageIsOpenButTheApiItCallsNeedsATokenUnderAuth) {
  auto& d = start({"--auth", "token"});
  auto c = d.client();
  auto page = c.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  expect_error(c.Get("/v1/spec-schema"), 401, "unauthorized", "");
}

TEST_F(Service, SpecSchemaIsTheParsersSchema) {
  auto& d = start();
  auto c = d.client();
  auto r = c.Get("/v1/spec-schema");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/schema+json");
  EXPECT_EQ(json::parse(r->body), spec_schema());
}

// render.png of a flat map: each method's METHOD 5 shading, computed here from the method (flat
// and unshadowed: N = c = B = (0,0,1), ao = 1, w_i = 1/sqrt 3), and the ground truth the same.
TEST_F(Service, RenderPngIsEachMethodsShadingUnderTheLight) {
  auto& d = start();
  auto r = submit({{"outputs", {"normal", "shadowed_normal", "ao", "bent_normal", "rnm"}},
                   {"bent_normal", {{"weighting", "uniform"}}},
                   {"format", {{"type", "float"}}},  // w_i = 1/sqrt 3 exactly enough
                   {"quality", "draft"}},
                  png16_of(test::flat(24, 16)));
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "");
  const std::string id = json::parse(r->body)["id"];
  ASSERT_EQ(wait_final(id)["state"], "succeeded");
  const double e = 30 * std::numbers::pi / 180, a = 60 * std::numbers::pi / 180;
  const double L[3] = {std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e)};
  const double b[3][3] = {{std::sqrt(2.0 / 3), 0, 1 / std::sqrt(3.0)},
                          {-1 / std::sqrt(6.0), 1 / std::sqrt(2.0), 1 / std::sqrt(3.0)},
                          {-1 / std::sqrt(6.0), -1 / std::sqrt(2.0), 1 / std::sqrt(3.0)}};
  double rnm = 0;
  for (const auto& bi : b)
    rnm += std::max(0.0, L[0] * bi[0] + L[1] * bi[1] + L[2] * bi[2]) / std::sqrt(3.0);
  auto c = d.client();
  for (const auto& [method, expected] :
       std::vector<std::pair<std::string, double>>{{"normal", 0.5},
                                                   {"shadowed_normal", 0.5},
                                                   {"bent_normal", 0.5},
                                                   {"rnm", rnm},
                                                   {"ground_truth", 0.5}}) {
    SCOPED_TRACE(method);
    auto png = c.Get(
        ("/v1/jobs/" + id + "/render.png?method=" + method + "&elevation=30&azimuth=60").c_str());
    ASSERT_TRUE(png);
    ASSERT_EQ(png->status, 200) << png->body;
    EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
    const MapImage m =
        io::decode_map(std::as_bytes(std::span(png->body.data(), png->body.size())), "r.png");
    ASSERT_EQ(m.width, 24);
    ASSERT_EQ(m.height, 16);
    ASSERT_EQ(m.channels(), 1);
    for (float v : m.pixels) ASSERT_NEAR(v, expected, 1.0 / 65535) << method;
  }
  // Refusals name the parameter.
  const std::string base = "/v1/jobs/" + id + "/render.png";
  expect_error(c.Get((base + "?method=phong").c_str()), 422, "invalid_argument", "phong", "method");
  expect_error(c.Get((base + "?elevation=95").c_str()), 422, "invalid_argument", "0-90",
               "elevation");
  expect_error(c.Get((base + "?elevation=-1").c_str()), 422, "invalid_argument", "0-90",
               "elevation");
  expect_error(c.Get((base + "?azimuth=inf").c_str()), 422, "invalid_argument", "inf", "azimuth");
  expect_error(c.Get((base + "?elevation=3x").c_str()), 422, "invalid_argument", "3x", "elevation");
  expect_error(c.Get("/v1/jobs/0000000000000000/render.png"), 404, "not_found", "");
  // A job without the maps a method reads: 404 naming the map.
  auto only_normal = submit({{"outputs", {"normal"}}}, png16_of(test::flat(8, 8)));
  ASSERT_TRUE(only_normal && only_normal->status == 202);
  const std::string plain = json::parse(only_normal->body)["id"];
  ASSERT_EQ(wait_final(plain)["state"], "succeeded");
  expect_error(c.Get(("/v1/jobs/" + plain + "/render.png?method=rnm").c_str()), 404, "not_found",
               "'rnm'", "method");
  expect_error(c.Get(("/v1/jobs/" + plain + "/render.png?method=bent_normal").c_str()), 404,
               "not_found", "'bent_normal'", "method");
  // The ground truth walks reference horizons on the CPU: bounded in size.
  auto big = submit({{"outputs", {"normal"}}}, png16_of(test::flat(1100, 1000)));
  ASSERT_TRUE(big && big->status == 202);
  const std::string big_id = json::parse(big->body)["id"];
  expect_error(c.Get(("/v1/jobs/" + big_id + "/render.png?method=ground_truth").c_str()), 413,
               "too_large", "1100 x 1000", "method");
}

// previews/{map}.png: each map's tile, at most 256 a side, the preview's colours: a flat map's
// normal is (0,0,1) -> (0.5, 0.5, 1), its ao 1 -> white; the horizon map has one too.
TEST_F(Service, MapPreviewsAreSmallAndColouredAsThePreviewAndTheManifestIsServed) {
  auto& d = start();
  auto r = submit({{"outputs", {"normal", "ao", "horizon"}}, {"quality", "draft"}},
                  png16_of(test::flat(600, 300)));
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "");
  const std::string id = json::parse(r->body)["id"];
  ASSERT_EQ(wait_final(id)["state"], "succeeded");
  auto c = d.client();
  for (const auto& [map, rgb] : std::vector<std::pair<std::string, std::array<float, 3>>>{
           {"normal", {0.5f, 0.5f, 1.0f}}, {"ao", {1.0f, 1.0f, 1.0f}}, {"horizon", {}}}) {
    SCOPED_TRACE(map);
    auto png = c.Get(("/v1/jobs/" + id + "/previews/" + map + ".png").c_str());
    ASSERT_TRUE(png);
    ASSERT_EQ(png->status, 200) << png->body;
    EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
    const MapImage m =
        io::decode_map(std::as_bytes(std::span(png->body.data(), png->body.size())), "p.png");
    EXPECT_EQ(m.width, 256);
    EXPECT_EQ(m.height, 128);
    EXPECT_EQ(m.channels(), 3);
    if (map != "horizon") {
      for (std::size_t i = 0; i < m.pixels.size(); ++i)
        ASSERT_NEAR(m.pixels[i], rgb[i % 3], 1.0 / 65535) << i;
    }
    auto again = c.Get(("/v1/jobs/" + id + "/previews/" + map + ".png").c_str(),
                       {{"If-None-Match", png->get_header_value("ETag")}});
    ASSERT_TRUE(again);
    EXPECT_EQ(again->status, 304);
    auto kept = c.Get(("/v1/jobs/" + id + "/previews/" + map + ".png").c_str());
    ASSERT_TRUE(kept);
    EXPECT_EQ(kept->body, png->body);  // streamed from the kept file
  }
  // The bake's manifest beside them: the same files and hashes the job lists.
  auto manifest = c.Get(("/v1/jobs/" + id + "/outputs/manifest.json").c_str());
  ASSERT_TRUE(manifest);
  ASSERT_EQ(manifest->status, 200) << manifest->body;
  EXPECT_EQ(manifest->get_header_value("Content-Type"), "application/json");
  const json m = json::parse(manifest->body);
  std::set<std::string> listed, in_manifest;
  const json job = get_job(id);
  for (const auto& o : job["outputs"]) listed.insert(o.value("sha256", ""));
  for (const auto& o : m["outputs"]) in_manifest.insert(o.value("sha256", ""));
  EXPECT_EQ(listed, in_manifest);
  EXPECT_TRUE(m.contains("device") && m.contains("stages") && m.contains("hbake_version"));
  expect_error(c.Get(("/v1/jobs/" + id + "/previews/rnm.png").c_str()), 404, "not_found", "'rnm'");
  expect_error(c.Get(("/v1/jobs/" + id + "/previews/nope.png").c_str()), 404, "not_found", "nope");
}

// height.png: the field as the bake read it; a float image beyond [0, 1] widens the range.
TEST_F(Service, HeightPngIsTheFieldTheBakeReadWithItsRange) {
  auto& d = start();
  auto c = d.client();
  const HeightField bumps = test::bumps(40, 20);
  auto r = submit({{"outputs", {"normal"}}}, png16_of(bumps));
  ASSERT_TRUE(r && r->status == 202);
  const std::string id = json::parse(r->body)["id"];
  auto png = c.Get(("/v1/jobs/" + id + "/height.png").c_str());
  ASSERT_TRUE(png);
  ASSERT_EQ(png->status, 200) << png->body;
  EXPECT_EQ(png->get_header_value("X-Hbake-Height-Range"), "0 1");
  MapImage m =
      io::decode_map(std::as_bytes(std::span(png->body.data(), png->body.size())), "h.png");
  ASSERT_EQ(m.width, 40);
  ASSERT_EQ(m.height, 20);
  for (std::size_t i = 0; i < m.pixels.size(); ++i)
    ASSERT_NEAR(m.pixels[i], bumps.values[i], 1.0 / 65535);
  // A float EXR from -0.5 to 2.
  MapImage f;
  f.name = "height";
  f.width = 4;
  f.height = 2;
  f.channel_names = {"Y"};
  f.pixels = {-0.5f, 0.0f, 0.5f, 1.0f, 1.5f, 2.0f, 0.25f, 0.75f};
  const auto exr = io::encode_map(f, {io::FileFormat::exr, io::PixelType::float32, "zip"});
  auto fr = submit({{"outputs", {"normal"}}},
                   std::string(reinterpret_cast<const char*>(exr.data()), exr.size()), "h.exr");
  ASSERT_TRUE(fr && fr->status == 202) << (fr ? fr->body : "");
  const std::string fid = json::parse(fr->body)["id"];
  auto fpng = c.Get(("/v1/jobs/" + fid + "/height.png").c_str());
  ASSERT_TRUE(fpng);
  ASSERT_EQ(fpng->status, 200) << fpng->body;
  EXPECT_EQ(fpng->get_header_value("X-Hbake-Height-Range"), "-0.5 2");
  m = io::decode_map(std::as_bytes(std::span(fpng->body.data(), fpng->body.size())), "h.png");
  for (std::size_t i = 0; i < m.pixels.size(); ++i)
    EXPECT_NEAR(m.pixels[i], (f.pixels[i] + 0.5) / 2.5, 1.0 / 65535) << i;
  expect_error(c.Get("/v1/jobs/0000000000000000/height.png"), 404, "not_found", "");
}

// Two daemons on one data dir once both ran and baked the same job at once: the second now
// exits non-zero, naming the lock file and the first one's pid.
TEST_F(Service, SecondDaemonOnTheSameDataDirRefusesNamingTheLock) {
  auto& d = start();
  const auto [status, out] = hbaked(serve_args(), 30);
  EXPECT_EQ(status, 1) << out;  // 124: it ran
  EXPECT_NE(out.find((dir_ / "var" / "hbaked.lock").string()), std::string::npos) << out;
  EXPECT_NE(out.find("pid " + std::to_string(d.pid())), std::string::npos) << out;
  EXPECT_EQ(d.client().Get("/readyz")->status, 200);  // the first one is untouched
  // The lock goes with the process, even after kill -9.
  d.kill9();
  daemon_->start();
  EXPECT_TRUE(daemon_->wait_ready());
}

// A damaged page refuses to start (it once started, said ready, and answered 500 to everything).
TEST_F(Service, DamagedStoreRefusesToStart) {
  auto& d = start();
  auto r = submit({{"outputs", {"normal"}}, {"quality", "draft"}}, read_file(kRocks));
  ASSERT_TRUE(r && r->status == 202);
  ASSERT_EQ(wait_final(json::parse(r->body)["id"])["state"], "succeeded");
  ASSERT_EQ(d.terminate(), 0);
  const fs::path db = dir_ / "var" / "jobs.sqlite";
  ASSERT_FALSE(fs::exists(dir_ / "var" / "jobs.sqlite-wal"));  // checkpointed on a clean exit
  {
    std::fstream f(db, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(4096);  // page 2
    const std::string garbage(4096, '\xa5');
    f.write(garbage.data(), static_cast<std::streamsize>(garbage.size()));
  }
  const auto [status, out] = hbaked(serve_args(), 60);
  EXPECT_EQ(status, 1) << out;
  EXPECT_NE(out.find("is damaged (quick_check"), std::string::npos) << out;
  EXPECT_NE(out.find("hbaked store recover"), std::string::npos) << out;
}

// A lost database beside job folders refuses to start (it once started as an empty queue);
// `hbaked store recover` rebuilds it: the finished job comes back succeeded with downloadable
// outputs, the unfinished ones queued with their spec, priority, times and idempotency key.
TEST_F(Service, LostStoreRefusesToStartUntilRecovered) {
  auto& d = start();
  const std::string rocks = read_file(kRocks);
  auto r = submit({{"outputs", {"normal", "ao"}}, {"quality", "draft"}}, rocks);
  ASSERT_TRUE(r && r->status == 202);
  const json done = wait_final(json::parse(r->body)["id"]);
  ASSERT_EQ(done["state"], "succeeded");
  const std::string blocker = submit_blocker();
  ASSERT_TRUE(wait_state(blocker, "running"));
  const json queued_spec = {{"outputs", {"normal"}}, {"quality", "draft"}, {"priority", 40}};
  auto q = submit(queued_spec, rocks, "queued.png", {{"Idempotency-Key", "recover-me"}});
  ASSERT_TRUE(q && q->status == 202);
  const json queued = json::parse(q->body);
  d.kill9();

  const fs::path var = dir_ / "var";
  for (const char* tail : {"-wal", "-shm"}) fs::remove(var / (std::string("jobs.sqlite") + tail));
  std::ofstream(var / "jobs.sqlite", std::ios::trunc).flush();  // 0 bytes
  auto [status, out] = hbaked(serve_args(), 60);
  EXPECT_EQ(status, 1) << out;
  EXPECT_NE(out.find("is empty"), std::string::npos) << out;
  EXPECT_NE(out.find("hbaked store recover --data-dir " + var.string()), std::string::npos) << out;
  fs::remove(var / "jobs.sqlite");
  std::tie(status, out) = hbaked(serve_args(), 60);
  EXPECT_EQ(status, 1) << out;
  EXPECT_NE(out.find("is missing"), std::string::npos) << out;

  std::tie(status, out) = hbaked("store recover --data-dir " + var.string());
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("recovered 3 job(s)"), std::string::npos) << out;
  EXPECT_NE(out.find("1 succeeded, 2 queued, 0 skipped"), std::string::npos) << out;

  daemon_->start();
  ASSERT_TRUE(daemon_->wait_ready());
  auto c = daemon_->client();
  // Recovering again while the daemon runs: refused by the lock.
  std::tie(status, out) = hbaked("store recover --data-dir " + var.string());
  EXPECT_EQ(status, 1) << out;
  EXPECT_NE(out.find("hbaked.lock"), std::string::npos) << out;

  const json back = get_job(done["id"]);
  EXPECT_EQ(back["state"], "succeeded");
  for (const char* key : {"created_at", "spec", "input", "priority"})
    EXPECT_EQ(back[key], done[key]) << key;
  ASSERT_EQ(back["outputs"].size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back["outputs"][i]["sha256"], done["outputs"][i]["sha256"]);
    auto file = c.Get(back["outputs"][i]["url"].get<std::string>().c_str());
    ASSERT_TRUE(file);
    ASSERT_EQ(file->status, 200) << file->body;
    EXPECT_EQ(sha256_hex(file->body), back["outputs"][i]["sha256"]);
  }
  const json again = get_job(queued["id"]);
  EXPECT_EQ(again["state"], "queued") << again.dump();  // behind the blocker (priority 50)
  for (const char* key : {"created_at", "spec", "input", "priority"})
    EXPECT_EQ(again[key], queued[key]) << key;
  auto replay = submit(queued_spec, rocks, "queued.png", {{"Idempotency-Key", "recover-me"}});
  ASSERT_TRUE(replay);
  EXPECT_EQ(replay->status, 200) << replay->body;
  EXPECT_EQ(json::parse(replay->body)["id"], queued["id"]);
  c.Delete(("/v1/jobs/" + blocker).c_str());
  const json baked = wait_final(queued["id"], 120);
  EXPECT_EQ(baked["state"], "succeeded") << baked.dump();
  EXPECT_EQ(baked["outputs"].size(), 1u);
}

// A store that fails while the daemon runs turns /readyz to 503 with the reason (here the jobs
// table is dropped behind the daemon's back).
TEST_F(Service, ReadyzIs503WithTheReasonWhileTheStoreFails) {
  auto& d = start();
  auto c = d.client();
  ASSERT_EQ(c.Get("/readyz")->status, 200);
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open((dir_ / "var" / "jobs.sqlite").c_str(), &db), SQLITE_OK);
    sqlite3_busy_timeout(db, 10000);
    const int rc = sqlite3_exec(db, "DROP TABLE jobs", nullptr, nullptr, nullptr);
    sqlite3_close(db);
    ASSERT_EQ(rc, SQLITE_OK);
  }
  auto r = c.Get("/readyz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 503);
  EXPECT_NE(r->body.find("store failing"), std::string::npos) << r->body;
  EXPECT_NE(r->body.find("no such table: jobs"), std::string::npos) << r->body;
  EXPECT_EQ(c.Get("/livez")->status, 200);
}

// DELETE ?purge=true removes a finished job's record and folder; a queued job is canceled and
// removed; a running one is refused (409) until it has stopped. Plain DELETE still cancels.
TEST_F(Service, PurgeRemovesFinishedJobsAndTheirFiles) {
  auto& d = start();
  auto c = d.client();
  auto r = submit({{"outputs", {"normal"}}, {"quality", "draft"}}, read_file(kRocks));
  ASSERT_TRUE(r && r->status == 202);
  const std::string id = json::parse(r->body)["id"];
  ASSERT_EQ(wait_final(id)["state"], "succeeded");
  const fs::path folder = dir_ / "var" / "jobs" / id;
  ASSERT_TRUE(fs::exists(folder / "out" / "normal.exr"));
  expect_error(c.Delete(("/v1/jobs/" + id).c_str()), 409, "conflict", "already succeeded");
  auto p = c.Delete(("/v1/jobs/" + id + "?purge=true").c_str());
  ASSERT_TRUE(p);
  EXPECT_EQ(p->status, 204) << p->body;
  expect_error(c.Get(("/v1/jobs/" + id).c_str()), 404, "not_found", "no job");
  EXPECT_FALSE(fs::exists(folder));
  expect_error(c.Delete(("/v1/jobs/" + id + "?purge=true").c_str()), 404, "not_found", id);

  const std::string running = submit_blocker();
  ASSERT_TRUE(wait_state(running, "running"));
  const std::string queued = submit_blocker();
  expect_error(c.Delete(("/v1/jobs/" + running + "?purge=true").c_str()), 409, "conflict",
               "is running");
  EXPECT_EQ(get_job(running)["state"], "running");
  EXPECT_TRUE(fs::exists(dir_ / "var" / "jobs" / running / "input"));
  p = c.Delete(("/v1/jobs/" + queued + "?purge=true").c_str());
  ASSERT_TRUE(p);
  EXPECT_EQ(p->status, 204) << p->body;
  EXPECT_FALSE(fs::exists(dir_ / "var" / "jobs" / queued));
  auto cancel = c.Delete(("/v1/jobs/" + running).c_str());
  ASSERT_TRUE(cancel && cancel->status == 200);
  ASSERT_EQ(wait_final(running)["state"], "canceled");
  p = c.Delete(("/v1/jobs/" + running + "?purge=true").c_str());
  ASSERT_TRUE(p);
  EXPECT_EQ(p->status, 204) << p->body;
  EXPECT_FALSE(fs::exists(dir_ / "var" / "jobs" / running));
  EXPECT_TRUE(json::parse(c.Get("/v1/jobs")->body)["jobs"].empty());
}

// --retain-hours: finished jobs go with their files once they are older than that.
TEST_F(Service, RetainHoursPurgesOldFinishedJobs) {
  auto& d = start({"--retain-hours", "0.001"});  // 3.6 s
  auto r = submit({{"outputs", {"normal"}}, {"quality", "draft"}}, read_file(kRocks));
  ASSERT_TRUE(r && r->status == 202);
  const std::string id = json::parse(r->body)["id"];
  ASSERT_EQ(wait_final(id)["state"], "succeeded");
  const auto finished = std::chrono::steady_clock::now();
  const fs::path folder = dir_ / "var" / "jobs" / id;
  EXPECT_TRUE(fs::exists(folder));
  auto c = d.client();
  bool gone = false;
  for (int i = 0; i < 600 && !gone; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    auto g = c.Get(("/v1/jobs/" + id).c_str());
    gone = g && g->status == 404;
  }
  ASSERT_TRUE(gone) << "not purged within 30 s";
  EXPECT_GE(std::chrono::steady_clock::now() - finished,
            std::chrono::milliseconds(2000));  // not at once
  // The record goes first, the folder right after it.
  for (int i = 0; i < 200 && fs::exists(folder); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_FALSE(fs::exists(folder));
}

// Disk full (a 4 MiB tmpfs as DATA/jobs): a submission answers 507 and leaves no folder; a job
// whose maps cannot be written fails with insufficient_storage, lists no outputs and leaves no
// partial files; with space again, jobs bake.
TEST_F(Service, DiskFullAnswers507AndLeavesNoPartialFiles) {
  const fs::path jobs = dir_ / "var" / "jobs";
  fs::create_directories(jobs);
  if (::mount("tmpfs", jobs.c_str(), "tmpfs", 0, "size=4m") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs (" << std::strerror(errno) << "): needs root";
  mounts_.push_back(jobs);
  auto& d = start();
  auto c = d.client();
  const std::string blocker = submit_blocker();
  ASSERT_TRUE(wait_state(blocker, "running"));
  const json spec = {{"outputs", {"normal", "ao", "shadowed_normal"}},
                     {"quality", "draft"},
                     {"format", {{"type", "float"}}}};
  auto r = submit(spec, read_file(kRocks));
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "");
  const std::string victim = json::parse(r->body)["id"];
  {
    std::ofstream fill(jobs / "filler", std::ios::binary);
    const std::string chunk(64 << 10, 'x');
    for (int i = 0; i < 128 && fill; ++i) {
      fill.write(chunk.data(), static_cast<std::streamsize>(chunk.size()));
      fill.flush();
    }
  }
  auto entries = [&] {
    std::set<std::string> names;
    for (const auto& e : fs::directory_iterator(jobs)) names.insert(e.path().filename());
    return names;
  };
  const auto before = entries();
  expect_error(submit({{"outputs", {"normal"}}}, read_file(kRocks)), 507, "insufficient_storage",
               "");
  EXPECT_EQ(entries(), before);  // no orphan folder

  c.Delete(("/v1/jobs/" + blocker).c_str());
  const json failed = wait_final(victim, 120);
  EXPECT_EQ(failed["state"], "failed") << failed.dump();
  EXPECT_EQ(failed["error"].value("code", ""), "insufficient_storage") << failed.dump();
  EXPECT_TRUE(failed["outputs"].empty()) << failed.dump();
  EXPECT_FALSE(fs::exists(jobs / victim / "out"));
  EXPECT_TRUE(fs::exists(jobs / victim / "input"));
  expect_error(c.Get(("/v1/jobs/" + victim + "/outputs/normal.exr").c_str()), 409, "conflict",
               "failed");

  fs::remove(jobs / "filler");
  auto ok = submit({{"outputs", {"normal"}}, {"quality", "draft"}}, read_file(kRocks));
  ASSERT_TRUE(ok && ok->status == 202) << (ok ? ok->body : "");
  EXPECT_EQ(wait_final(json::parse(ok->body)["id"])["state"], "succeeded");
}

// The whole data dir on a full disk (a 32 MiB tmpfs): a submission answers 507 and /readyz says
// disk_full, but the requests that free space work (a cancel, a purge: the daemon releases its
// reserve for them); once space is back the daemon is ready and takes jobs again (issue 29).
TEST_F(Service, AFullDiskIsRecoveredThroughTheApi) {
  const fs::path var = dir_ / "var";
  fs::create_directories(var);
  if (::mount("tmpfs", var.c_str(), "tmpfs", 0, "size=32m") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs (" << std::strerror(errno) << "): needs root";
  mounts_.push_back(var);
  auto& d = start();
  auto c = d.client();
  const json small = {{"outputs", {"normal"}}, {"quality", "draft"}};
  auto r = submit(small, read_file(kRocks));
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "");
  const std::string done = json::parse(r->body)["id"];
  ASSERT_EQ(wait_final(done)["state"], "succeeded");
  const std::string blocker = submit_blocker();
  ASSERT_TRUE(wait_state(blocker, "running"));
  r = submit(small, read_file(kRocks));
  ASSERT_TRUE(r && r->status == 202);
  const std::string queued = json::parse(r->body)["id"];

  {  // every byte of the disk taken
    std::ofstream fill(var / "filler", std::ios::binary);
    const std::string chunk(64 << 10, 'x');
    while (fill.write(chunk.data(), static_cast<std::streamsize>(chunk.size())) && fill.flush()) {
    }
  }
  expect_error(submit(small, read_file(kRocks)), 507, "insufficient_storage", "");
  const auto full = c.Get("/readyz");
  ASSERT_TRUE(full);
  EXPECT_EQ(full->status, 503);
  EXPECT_NE(full->body.find("disk_full"), std::string::npos) << full->body;

  auto cancel = c.Delete(("/v1/jobs/" + queued).c_str());
  ASSERT_TRUE(cancel);
  EXPECT_EQ(cancel->status, 200) << cancel->body;
  EXPECT_EQ(get_job(queued)["state"], "canceled");
  auto purge = c.Delete(("/v1/jobs/" + done + "?purge=true").c_str());
  ASSERT_TRUE(purge);
  EXPECT_EQ(purge->status, 204) << purge->body;
  EXPECT_FALSE(fs::exists(var / "jobs" / done));
  cancel = c.Delete(("/v1/jobs/" + blocker).c_str());
  ASSERT_TRUE(cancel);
  EXPECT_EQ(cancel->status, 200) << cancel->body;
  EXPECT_EQ(wait_final(blocker)["state"], "canceled");

  fs::remove(var / "filler");
  EXPECT_TRUE(d.wait_ready()) << c.Get("/readyz")->body;
  r = submit(small, read_file(kRocks));
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "");
  EXPECT_EQ(wait_final(json::parse(r->body)["id"])["state"], "succeeded");
}

// The committed OpenAPI document lists exactly the routes the server mounts.
TEST(OpenApi, DocumentMatchesTheRoutes) {
  const json doc = json::parse(service::openapi_document());
  std::set<std::pair<std::string, std::string>> documented, served;
  for (const auto& [path, methods] : doc["paths"].items())
    for (const auto& [method, op] : methods.items()) documented.insert({method, path});
  for (const auto& r : service::api_routes()) served.insert({r.method, r.path});
  EXPECT_EQ(documented, served);
  EXPECT_EQ(doc["openapi"], "3.0.3");
  // The map enum is the map table's; the conversion formats are the spec table's format.file.
  EXPECT_EQ(doc["components"]["schemas"]["MapName"]["enum"].get<std::vector<std::string>>(),
            map_names());
  const json& format = doc["paths"]["/v1/jobs/{id}/outputs/{file}"]["get"]["parameters"][2];
  EXPECT_EQ(format["name"], "format");
  EXPECT_EQ(format["schema"]["enum"].get<std::vector<std::string>>(),
            spec::field("format.file").choices);
}

}  // namespace
}  // namespace hbake
