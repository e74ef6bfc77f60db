// The hbake client against a fake server (cpp-httplib on loopback) implementing just enough of
// docs/api.md: the library in-process, and the real `hbake` binary for its exit codes.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "api_client.hpp"
#include "batch.hpp"
#include "commands.hpp"
#include "fetch.hpp"
#include "job_watch.hpp"
#include "sse_parser.hpp"

namespace {

namespace fs = std::filesystem;
using hbake::client::json;
namespace hc = hbake::client;

const std::string kJobId = "6f1c0d9a3b2e4c5d";

json make_job(const std::string& state, double fraction = -1, const std::string& stage = "") {
  json j = {{"id", kJobId},
            {"state", state},
            {"priority", 50},
            {"created_at", "2026"},
            {"finished_at", nullptr},
            {"error", nullptr},
            {"outputs", json::array()},
            {"progress", nullptr}};
  if (fraction >= 0)
    j["progress"] = {{"fraction", fraction}, {"stage", stage}, {"eta_seconds", nullptr}};
  return j;
}

json error_body(const std::string& code, const std::string& message, const std::string& field) {
  return {{"error", {{"code", code}, {"message", message}, {"field", field}}}};
}

// What the fake server saw of the last POST /v1/jobs.
struct SeenSubmit {
  bool multipart = false;
  std::string spec_text, spec_content_type, height_bytes, height_filename;
  std::string content_length, authorization, idempotency_key;
};

// A scripted stand-in for hbaked serve. Each GET /v1/jobs/{id} returns the next entry of
// `jobs` (the last one repeats); the event stream sends `sse_chunks`, then ends or breaks.
class FakeServer {
 public:
  FakeServer() {
    server_.set_keep_alive_timeout(1);
    server_.Post("/v1/jobs", [this](const httplib::Request& req, httplib::Response& res) {
      std::lock_guard lock(mutex_);
      submit.multipart = req.is_multipart_form_data();
      if (req.has_file("spec")) {
        submit.spec_text = req.get_file_value("spec").content;
        submit.spec_content_type = req.get_file_value("spec").content_type;
      }
      if (req.has_file("height")) {
        submit.height_bytes = req.get_file_value("height").content;
        submit.height_filename = req.get_file_value("height").filename;
      }
      submit.content_length = req.get_header_value("Content-Length");
      submit.authorization = req.get_header_value("Authorization");
      submit.idempotency_key = req.get_header_value("Idempotency-Key");
      ++submits;
      if (submit_error) return reply(res, submit_error->first, submit_error->second);
      reply(res, submit_status, jobs.front());
    });
    server_.Get(R"(/v1/jobs/([^/]+))", [this](const httplib::Request& req, httplib::Response& res) {
      std::lock_guard lock(mutex_);
      if (req.matches[1] != kJobId)
        return reply(res, 404, error_body("not_found", "no job " + req.matches[1].str(), ""));
      ++job_gets;
      reply(res, 200, jobs[std::min(job_index_++, jobs.size() - 1)]);
    });
    server_.Get(
        R"(/v1/jobs/([^/]+)/events)", [this](const httplib::Request&, httplib::Response& res) {
          std::lock_guard lock(mutex_);
          ++event_streams;
          if (sse_status != 200)
            return reply(res, sse_status, error_body("too_many_streams", "SSE subscriber cap", ""));
          const auto chunks = sse_chunks;
          const bool breaks = sse_breaks;
          res.set_chunked_content_provider(
              "text/event-stream", [chunks, breaks](std::size_t, httplib::DataSink& sink) {
                for (const auto& c : chunks) {
                  sink.write(c.data(), c.size());
                  std::this_thread::sleep_for(std::chrono::milliseconds(5));
                }
                if (breaks) return false;  // drop the connection mid-stream
                sink.done();
                return true;
              });
        });
    server_.Get(R"(/v1/jobs/([^/]+)/outputs/(.+))",
                [this](const httplib::Request& req, httplib::Response& res) {
                  std::lock_guard lock(mutex_);
                  output_formats.push_back(req.get_param_value("format"));
                  const auto it = outputs.find(req.matches[2]);
                  if (it == outputs.end())
                    return reply(res, 404, error_body("not_found", "no such map", ""));
                  if (it->second == "FAIL")
                    return reply(res, 500, error_body("internal", "disk on fire", ""));
                  res.set_content(it->second, "application/octet-stream");
                });
    server_.Delete(R"(/v1/jobs/([^/]+))", [this](const httplib::Request&, httplib::Response& res) {
      std::lock_guard lock(mutex_);
      ++cancels;
      if (hc::is_final_state(jobs.back()["state"]))
        return reply(res, 409, error_body("conflict", "job already finished", ""));
      reply(res, 200, make_job("canceled"));
    });
    server_.Get("/v1/jobs", [this](const httplib::Request& req, httplib::Response& res) {
      std::lock_guard lock(mutex_);
      list_query = req.get_param_value("state") + "|" + req.get_param_value("limit");
      reply(res, 200, {{"jobs", {jobs.back()}}, {"next_page_token", nullptr}});
    });
    server_.Get("/v1/devices", [](const httplib::Request&, httplib::Response& res) {
      reply(res, 200,
            {{"devices",
              {{{"id", "pocl:0"},
                {"name", "cpu"},
                {"kind", "cpu"},
                {"state", "idle"},
                {"job", nullptr}}}}});
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    while (!server_.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~FakeServer() {
    server_.stop();
    thread_.join();
  }

  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  std::lock_guard<std::mutex> lock() { return std::lock_guard(mutex_); }

  // Scripted behaviour and what was seen; touch them under lock() once requests run.
  std::vector<json> jobs = {make_job("queued")};
  std::vector<std::string> sse_chunks;
  bool sse_breaks = false;
  int sse_status = 200;
  std::map<std::string, std::string> outputs;  // "ao.exr" -> bytes ("FAIL": answer 500)
  std::optional<std::pair<int, json>> submit_error;
  int submit_status = 202;  // 200: the job the Idempotency-Key already had
  SeenSubmit submit;
  int submits = 0, job_gets = 0, event_streams = 0, cancels = 0;
  std::vector<std::string> output_formats;
  std::string list_query;

 private:
  static void reply(httplib::Response& res, int status, const json& body) {
    res.status = status;
    res.set_content(body.dump(), "application/json");
  }

  std::mutex mutex_;
  std::size_t job_index_ = 0;
  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
};

// A port with a bound socket that does not listen: connecting is refused at once.
class ClosedPort {
 public:
  ClosedPort() {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
  }
  ~ClosedPort() { ::close(fd_); }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }

 private:
  int fd_ = -1;
  int port_ = 0;
};

class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() / ("hbake_client_test_" + std::to_string(::getpid()) + "_" +
                                         info->test_suite_name() + "_" + info->name());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_text(const fs::path& p, const std::string& s) {
  std::ofstream(p, std::ios::binary) << s;
}

std::vector<std::string> temp_files_in(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".part-") != std::string::npos)
      out.push_back(e.path().filename().string());
  return out;
}

hc::ClientOptions at(const std::string& url) {
  hc::ClientOptions o;
  o.server = url;
  return o;
}

hc::GlobalOptions options_for(const std::string& url) {
  hc::GlobalOptions g;
  g.client.server = url;
  g.wait.poll_interval = std::chrono::milliseconds(20);
  return g;
}

const std::string kProgress42 =
    "event: progress\ndata: {\"fraction\": 0.42, \"stage\": \"horizon_integrate\", "
    "\"eta_seconds\": 1.3}\n\n";

// --- SSE parsing ---------------------------------------------------------------------

TEST(ClientSse, ParsesEventsAcrossSplitsAndIgnoresKeepalives) {
  hc::SseParser p;
  const std::string stream =
      ": keepalive\n\nevent: state\ndata: {\"state\":\"running\"}\n\n: keepalive\n\n"
      "event: progress\r\ndata: {\"fraction\":\r\ndata: 0.5}\r\n\r\n"
      "data: plain\n\nid: 7\nevent: state\ndata: \"succeeded\"\n\n";
  // Feed one byte at a time: every split point must work, CRLF included.
  std::vector<hc::SseEvent> events;
  for (char c : stream)
    for (auto& e : p.feed(&c, 1)) events.push_back(e);
  ASSERT_EQ(events.size(), 4u);
  EXPECT_EQ(events[0].name, "state");
  EXPECT_EQ(json::parse(events[0].data)["state"], "running");
  EXPECT_EQ(events[1].name, "progress");
  EXPECT_EQ(events[1].data, "{\"fraction\":\n0.5}");
  EXPECT_EQ(events[2].name, "message");
  EXPECT_EQ(events[2].data, "plain");
  EXPECT_EQ(events[3].id, "7");
  EXPECT_EQ(p.comments(), 2u);
  // A comment alone dispatches nothing.
  EXPECT_TRUE(hc::SseParser().feed(": keepalive\n\n").empty());
}

TEST(ClientProgress, PlainLinesWhenNotATerminal) {
  std::ostringstream out;
  {
    hc::ProgressReporter r(out, false);
    r.update({"queued", "", std::nullopt, std::nullopt});
    r.update({"running", "horizon_integrate", 0.42, std::nullopt});
    r.update({"running", "horizon_integrate", 0.45, 1.0});  // same 10% step: no line
    r.update({"running", "horizon_integrate", 0.51, 0.5});
    r.update({"succeeded", "horizon_integrate", 1.0, std::nullopt});
  }
  EXPECT_EQ(out.str(),
            "queued\nrunning horizon_integrate 42%\nrunning horizon_integrate 51% (ETA 0.5 s)\n"
            "succeeded\n");
}

TEST(ClientProgress, BarRedrawnWithCarriageReturnOnATerminal) {
  std::ostringstream out;
  {
    hc::ProgressReporter r(out, true);
    r.update({"running", "horizon_integrate", 0.5, 2.0});
    r.update({"running", "upload", 1.0, std::nullopt});
  }
  const std::string s = out.str();
  EXPECT_EQ(s.front(), '\r');
  EXPECT_NE(s.find("[############............] 50% horizon_integrate  ETA 2.0 s"),
            std::string::npos);
  EXPECT_NE(s.find("\rrunning [########################] 100% upload"), std::string::npos);
  EXPECT_EQ(s.back(), '\n');
}

// --- the library against the fake server ------------------------------------------------------

TEST(ClientApi, SubmitSendsMultipartSpecAndHeightWithHeaders) {
  FakeServer server;
  TempDir dir;
  write_text(
      dir.path() / "spec.json",
      R"({"outputs": ["normal"], "depth": 0.08, "borders": "wrap", "horizon": {"steps": 64}})");
  const std::string height("\x89PNG\r\n\x1a\n\0\x01\x02 binary", 18);
  write_text(dir.path() / "rocks.png", height);

  hc::GlobalOptions g = options_for(server.url());
  g.client.token = "s3cret";
  std::ostringstream out, err;
  hc::Commands c(g, hc::Console{out, err, false});
  hc::SubmitArgs a;
  a.heights = {(dir.path() / "rocks.png").string()};
  a.spec.spec_file = (dir.path() / "spec.json").string();
  a.spec.given["depth"] = 0.1;
  a.spec.given["borders"] = "clamp";
  a.spec.given["horizon.steps"] = 32;
  a.spec.given["quality"] = "draft";
  a.idempotency_key = "key-1";
  EXPECT_EQ(c.submit(a), 0);
  EXPECT_EQ(out.str(), kJobId + "\n");

  auto lock = server.lock();
  const SeenSubmit& s = server.submit;
  EXPECT_TRUE(s.multipart);
  EXPECT_EQ(json::parse(s.spec_text), json({{"outputs", {"normal"}},
                                            {"depth", 0.1},
                                            {"borders", "clamp"},
                                            {"quality", "draft"},
                                            {"horizon", {{"steps", 32}}}}));
  EXPECT_EQ(s.spec_content_type, "application/json");
  EXPECT_EQ(s.height_filename, "rocks.png");
  EXPECT_EQ(s.height_bytes, height);
  EXPECT_FALSE(s.content_length.empty());  // the server refuses chunked uploads (411)
  EXPECT_EQ(s.authorization, "Bearer s3cret");
  EXPECT_EQ(s.idempotency_key, "key-1");
}

TEST(ClientApi, ErrorJsonBecomesClientErrorWithStatusCodeAndField) {
  FakeServer server;
  server.submit_error = {
      422, error_body("invalid_spec", "borders: 'mirror' is not one of wrap, clamp", "borders")};
  hc::ApiClient api(at(server.url()));
  try {
    api.submit({});
    FAIL() << "no throw";
  } catch (const hc::ClientError& e) {
    EXPECT_EQ(e.kind(), hc::ErrorKind::http);
    EXPECT_EQ(e.status(), 422);
    EXPECT_EQ(e.code(), "invalid_spec");
    EXPECT_EQ(e.field(), "borders");
    EXPECT_EQ(hc::error_line(e), "hbake: error: borders: 'mirror' is not one of wrap, clamp");
    EXPECT_EQ(hc::exit_code_for(e), 2);
  }
  // A message without its field gets the field prefixed; 5xx and 429 are server trouble (1).
  const hc::ClientError bare(hc::ErrorKind::http, "must be a number", 422, "invalid_spec", "depth");
  EXPECT_EQ(hc::error_line(bare), "hbake: error: depth: must be a number");
  EXPECT_EQ(hc::exit_code_for(hc::ClientError(hc::ErrorKind::http, "x", 500)), 1);
  EXPECT_EQ(hc::exit_code_for(hc::ClientError(hc::ErrorKind::http, "x", 429)), 1);
  EXPECT_EQ(hc::exit_code_for(hc::ClientError(hc::ErrorKind::http, "x", 404)), 2);
  try {
    api.job("nope");
    FAIL() << "no throw";
  } catch (const hc::ClientError& e) {
    EXPECT_EQ(e.status(), 404);
    EXPECT_EQ(e.code(), "not_found");
  }
}

TEST(ClientApi, UnreachableServerIsItsOwnKind) {
  ClosedPort port;
  hc::ApiClient api(at(port.url()));
  try {
    api.devices();
    FAIL() << "no throw";
  } catch (const hc::ClientError& e) {
    EXPECT_EQ(e.kind(), hc::ErrorKind::unreachable);
    EXPECT_EQ(hc::exit_code_for(e), 3);
    EXPECT_NE(std::string(e.what()).find("cannot reach " + port.url()), std::string::npos);
  }
  EXPECT_THROW(hc::ApiClient(at("ftp://x")), hc::ClientError);
}

TEST(ClientWatch, FollowsEventsAndIgnoresKeepalives) {
  FakeServer server;
  server.jobs = {make_job("queued"), make_job("succeeded", 1.0, "encode")};
  server.sse_chunks = {
      ": keepalive\n\n",         "event: state\ndata: {\"state\": \"running\"}\n\n",
      kProgress42.substr(0, 30), kProgress42.substr(30),
      ": keepalive\n\n",         "event: state\ndata: {\"state\": \"succeeded\"}\n\n"};
  hc::ApiClient api(at(server.url()));
  std::ostringstream lines;
  hc::ProgressReporter progress(lines, false);
  std::vector<std::string> states;
  const json job = hc::wait_for_job(api, kJobId, {std::chrono::milliseconds(20), true},
                                    [&](const hc::JobView& v) {
                                      states.push_back(v.state);
                                      progress.update(v);
                                    });
  EXPECT_EQ(job["state"], "succeeded");
  EXPECT_EQ(lines.str(), "queued\nrunning\nrunning horizon_integrate 42% (ETA 1.3 s)\nsucceeded\n");
  auto lock = server.lock();
  EXPECT_EQ(server.event_streams, 1);
  EXPECT_EQ(server.job_gets, 2);  // before the stream, and the final job after it
}

TEST(ClientWatch, BrokenStreamFallsBackToPolling) {
  FakeServer server;
  server.jobs = {make_job("queued"), make_job("running", 0.5, "horizon_integrate"),
                 make_job("running", 0.8, "horizon_integrate"), make_job("succeeded")};
  server.sse_chunks = {"event: state\ndata: {\"state\": \"running\"}\n\n", kProgress42};
  server.sse_breaks = true;
  hc::ApiClient api(at(server.url()));
  std::ostringstream lines;
  hc::ProgressReporter progress(lines, false);
  const json job = hc::wait_for_job(api, kJobId, {std::chrono::milliseconds(20), true},
                                    [&](const hc::JobView& v) { progress.update(v); });
  EXPECT_EQ(job["state"], "succeeded");
  EXPECT_EQ(lines.str(),
            "queued\nrunning\nrunning horizon_integrate 42% (ETA 1.3 s)\n"
            "running horizon_integrate 50%\nrunning horizon_integrate 80%\nsucceeded\n");
  auto lock = server.lock();
  EXPECT_EQ(server.event_streams, 1);
  EXPECT_EQ(server.job_gets, 4);
}

TEST(ClientWatch, RefusedStreamFallsBackToPolling) {
  FakeServer server;
  server.jobs = {make_job("running", 0.1, "upload"), make_job("failed")};
  server.sse_status = 503;
  hc::ApiClient api(at(server.url()));
  const json job = hc::wait_for_job(api, kJobId, {std::chrono::milliseconds(20), true}, nullptr);
  EXPECT_EQ(job["state"], "failed");
  // A job that does not exist is an error, not a reason to poll forever.
  EXPECT_THROW(hc::wait_for_job(api, "nope", {}, nullptr), hc::ClientError);
}

// --- fetch ------------------------------------------------------------------------------------

json succeeded_job_with(FakeServer& server, const TempDir& dir) {
  json job = make_job("succeeded");
  for (const std::string map : {"ao", "normal"}) {
    const std::string bytes = "EXR bytes of " + map;
    server.outputs[map + ".exr"] = bytes;
    write_text(dir.path() / "tmp.bin", bytes);
    job["outputs"].push_back({{"map", map},
                              {"file", map + ".exr"},
                              {"bytes", bytes.size()},
                              {"sha256", hc::sha256_file(dir.path() / "tmp.bin")},
                              {"url", "/v1/jobs/" + kJobId + "/outputs/" + map + ".exr"}});
  }
  fs::remove(dir.path() / "tmp.bin");
  server.jobs = {job};
  return job;
}

TEST(ClientFetch, WritesEveryOutputAndJobJsonAtomically) {
  FakeServer server;
  TempDir dir;
  const json job = succeeded_job_with(server, dir);
  const fs::path out = dir.path() / "maps";
  fs::create_directories(out);
  write_text(out / "ao.exr", "an older bake");
  hc::ApiClient api(at(server.url()));
  const auto files = hc::fetch_outputs(api, job, {out, ""});
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(read_text(out / "ao.exr"), "EXR bytes of ao");
  EXPECT_EQ(read_text(out / "normal.exr"), "EXR bytes of normal");
  EXPECT_EQ(json::parse(read_text(out / "job.json")), job);
  EXPECT_TRUE(temp_files_in(out).empty());

  // Converted formats: ?format= on the map's URL, the matching extension.
  const auto png = hc::fetch_outputs(api, job, {out, "png16"});
  EXPECT_EQ(png[0], out / "ao.png");
  EXPECT_EQ(read_text(out / "normal.png"), "EXR bytes of normal");
  auto lock = server.lock();
  EXPECT_EQ(server.output_formats, (std::vector<std::string>{"", "", "png16", "png16"}));
}

TEST(ClientFetch, FailedOrCorruptDownloadLeavesThePreviousFile) {
  FakeServer server;
  TempDir dir;
  json job = succeeded_job_with(server, dir);
  write_text(dir.path() / "normal.exr", "previous normal");
  {
    auto lock = server.lock();
    server.outputs["normal.exr"] = "FAIL";
  }
  hc::ApiClient api(at(server.url()));
  try {
    hc::fetch_outputs(api, job, {dir.path(), ""});
    FAIL() << "no throw";
  } catch (const hc::ClientError& e) {
    EXPECT_EQ(e.status(), 500);
    EXPECT_EQ(hc::exit_code_for(e), 1);
  }
  EXPECT_EQ(read_text(dir.path() / "normal.exr"), "previous normal");
  EXPECT_FALSE(fs::exists(dir.path() / "job.json"));
  EXPECT_TRUE(temp_files_in(dir.path()).empty());

  // Same size, other bytes: the SHA-256 check refuses it.
  {
    auto lock = server.lock();
    server.outputs["normal.exr"] = "EXR bytes of NORMAL";
  }
  EXPECT_THROW(hc::fetch_outputs(api, job, {dir.path(), ""}), hc::ClientError);
  EXPECT_EQ(read_text(dir.path() / "normal.exr"), "previous normal");
  EXPECT_TRUE(temp_files_in(dir.path()).empty());

  // A file name that would leave the folder is refused.
  job["outputs"][0]["file"] = "../evil.exr";
  EXPECT_THROW(hc::fetch_outputs(api, job, {dir.path(), ""}), hc::ClientError);
  EXPECT_FALSE(fs::exists(dir.path().parent_path() / "evil.exr"));
}

// --- the hbake binary: exit codes and what it prints -----------------------------------------

struct CliRun {
  int code = -1;
  std::string out, err;
};

CliRun run_hbake(const std::string& args, const std::string& env = "") {
  const fs::path err_file =
      fs::temp_directory_path() / ("hbake_client_test_stderr_" + std::to_string(::getpid()));
  const std::string cmd = "env -u HBAKE_SERVER -u HBAKE_TOKEN " + env + " '" HBAKE_CLIENT_BIN "' " +
                          args + " 2>'" + err_file.string() + "' </dev/null";
  CliRun r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = ::pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = read_text(err_file);
  fs::remove(err_file);
  return r;
}

TEST(ClientBatch, InputsExpandFoldersAndPatternsOnceEachInOrder) {
  TempDir dir;
  fs::create_directories(dir.path() / "maps");
  for (const char* f : {"b.png", "a.PNG", "c.exr", "readme.txt", "d.tif"})
    std::ofstream(dir.path() / "maps" / f) << "x";
  const std::string maps = (dir.path() / "maps").string();
  std::vector<std::string> got;
  for (const auto& p : hc::expand_batch_inputs({maps})) got.push_back(p.filename().string());
  EXPECT_EQ(got, (std::vector<std::string>{"a.PNG", "b.png", "c.exr", "d.tif"}));
  // A pattern, then a file already named: each file once, in first-seen order.
  got.clear();
  for (const auto& p :
       hc::expand_batch_inputs({maps + "/[bc].*", maps + "/b.png", maps + "/d.tif"}))
    got.push_back(p.filename().string());
  EXPECT_EQ(got, (std::vector<std::string>{"b.png", "c.exr", "d.tif"}));
  EXPECT_THROW(hc::expand_batch_inputs({maps + "/*.jpg"}), hc::ClientError);
  EXPECT_THROW(hc::expand_batch_inputs({maps + "/missing.png"}), hc::ClientError);
  fs::create_directories(dir.path() / "empty");
  EXPECT_THROW(hc::expand_batch_inputs({(dir.path() / "empty").string()}), hc::ClientError);
}

TEST(ClientBatch, NamesAreStemsWithRepeatsNumbered) {
  EXPECT_EQ(hc::batch_names({"x/rock.png", "y/rock.exr", "z/moss.png", "w/rock.tif"}),
            (std::vector<std::string>{"rock", "rock-2", "moss", "rock-3"}));
  // Unique whatever the stems (a stem may look like a suffixed one) and ignoring case; the same
  // names as the Python client's submit_many.
  EXPECT_EQ(hc::batch_names({"x/a.png", "y/a.tif", "z/a-2.png", "Rock.png", "rock.exr"}),
            (std::vector<std::string>{"a", "a-2", "a-2-2", "Rock", "rock-2"}));
}

TEST(ClientBatch, KeyFollowsTheBytesAndTheSpecNotItsKeyOrder) {
  const json a = json::parse(R"({"outputs": ["ao"], "depth": 0.05})");
  const json b = json::parse(R"({"depth": 0.05, "outputs": ["ao"]})");
  const std::string k = hc::batch_key("height bytes", a);
  EXPECT_EQ(k.rfind("hbake-batch-", 0), 0u);
  EXPECT_EQ(k.size(), std::string("hbake-batch-").size() + 64);
  EXPECT_EQ(k, hc::batch_key("height bytes", b));
  EXPECT_NE(k, hc::batch_key("height bytez", a));
  EXPECT_NE(k, hc::batch_key("height bytes", json::parse(R"({"outputs": ["ao"], "depth": 0.06})")));
  // The Python client's key for the same bytes and spec: hbake.batch_key(b"height bytes",
  // {"outputs": ["ao"], "depth": 0.05}) in client/python gives this, so both clients' batches
  // find each other's jobs.
  EXPECT_EQ(k, "hbake-batch-2769b0b3dd1b5748ed777431aeaf13e46ffaf7e4a64b76dc09826f335af74ce8");
  EXPECT_EQ(k, "hbake-batch-" + hc::sha256_bytes(hc::sha256_bytes("height bytes") + "\n" +
                                                 R"({"depth":0.05,"outputs":["ao"]})"));
}

TEST(ClientBatch, SecondsBetweenTheServersTimestamps) {
  EXPECT_DOUBLE_EQ(*hc::seconds_between("2026-12-13T23:10:00.250Z", "2026-12-13T23:10:07.750Z"),
                   7.5);
  EXPECT_DOUBLE_EQ(*hc::seconds_between("2026-12-31T23:59:59Z", "2027-01-01T00:00:01.5Z"), 2.5);
  EXPECT_FALSE(hc::seconds_between("", "2026-12-13T23:10:07.750Z"));
  EXPECT_FALSE(hc::seconds_between("2026-12-13T23:10:00.250", "2026-12-13T23:10:07.750Z"));
  EXPECT_FALSE(hc::seconds_between("2026-12-13T23:10:00.2x5Z", "2026-12-13T23:10:07.750Z"));
}

// A batch of one map against the fake server, into dir/out; `stop`, when given, interrupts it.
std::vector<hc::BatchItem> batch_of_one(FakeServer& server, const TempDir& dir,
                                        const std::function<void(const hc::BatchItem&)>& seen,
                                        std::atomic<bool>* stop = nullptr,
                                        bool keep_running = false) {
  write_text(dir.path() / "rock.png", "height bytes");
  hc::BatchOptions options{
      dir.path() / "out", 2, {std::chrono::milliseconds(20), true, stop}, keep_running, {}};
  return hc::run_batch(at(server.url()), {dir.path() / "rock.png"}, json::object(), options, seen);
}

TEST(ClientBatch, AReattachedJobShowsItsBakeTimeAndARerunSkipsTheMap) {
  FakeServer server;
  TempDir dir;
  json done = succeeded_job_with(server, dir);
  done["started_at"] = "2026-12-13T23:10:00.250Z";
  done["finished_at"] = "2026-12-13T23:10:07.750Z";
  server.jobs = {make_job("running", 0.5, "horizon_integrate"), done};
  server.submit_status = 200;  // the key's job from an earlier run
  const auto items = batch_of_one(server, dir, nullptr);
  ASSERT_EQ(items.size(), 1u);
  EXPECT_EQ(items[0].state, "succeeded");
  EXPECT_EQ(items[0].obtained, "reattached");
  ASSERT_TRUE(items[0].bake_seconds);
  EXPECT_DOUBLE_EQ(*items[0].bake_seconds, 7.5);  // the job's, not this run's wait
  EXPECT_TRUE(items[0].ended);
  EXPECT_EQ(read_text(dir.path() / "out" / "rock" / "ao.exr"), "EXR bytes of ao");

  const auto again = batch_of_one(server, dir, nullptr);
  EXPECT_EQ(again[0].state, "succeeded");
  EXPECT_EQ(again[0].obtained, "skipped");
  EXPECT_FALSE(again[0].bake_seconds);
  EXPECT_TRUE(again[0].job_id.empty());
  auto lock = server.lock();
  EXPECT_EQ(server.submits, 1);  // the rerun asked nothing
}

TEST(ClientBatch, AnInterruptCancelsTheJobInFlightUnlessKeptRunning) {
  FakeServer server;
  TempDir dir;
  server.jobs = {make_job("running", 0.3, "horizon_integrate")};
  std::atomic<bool> stop{false};
  auto interrupt_when_running = [&](const hc::BatchItem& i) {
    if (i.state == "running") stop = true;
  };
  auto items = batch_of_one(server, dir, interrupt_when_running, &stop);
  EXPECT_EQ(items[0].state, "canceled");
  EXPECT_EQ(items[0].obtained, "baked");
  EXPECT_EQ(items[0].error, "interrupted: canceled");
  {
    auto lock = server.lock();
    EXPECT_EQ(server.cancels, 1);
  }
  stop = false;
  items = batch_of_one(server, dir, interrupt_when_running, &stop, true);
  EXPECT_EQ(items[0].state, "running");
  EXPECT_EQ(items[0].error, "interrupted: left running on the server");
  {
    auto lock = server.lock();
    EXPECT_EQ(server.cancels, 1);
  }
  // Interrupted before it starts: nothing is submitted.
  items = batch_of_one(server, dir, nullptr, &stop);
  EXPECT_EQ(items[0].state, "pending");
  EXPECT_TRUE(items[0].obtained.empty());
  auto lock = server.lock();
  EXPECT_EQ(server.submits, 2);
}

TEST(ClientCli, HelpListsEveryCommandAndTheExitCodes) {
  const CliRun r = run_hbake("--help");
  EXPECT_EQ(r.code, 0);
  for (const char* word : {"submit", "status", "watch", "fetch", "cancel", "list", "devices",
                           "--server", "--token", "--json", "Exit codes"})
    EXPECT_NE(r.out.find(word), std::string::npos) << word;
  const CliRun s = run_hbake("submit --help");
  EXPECT_EQ(s.code, 0);
  for (const char* word :
       {"--spec", "--outputs", "--depth", "--borders", "--quality", "--directions", "--steps",
        "--normal-y", "--priority", "--idempotency-key", "--wait", "--out"})
    EXPECT_NE(s.out.find(word), std::string::npos) << word;
}

TEST(ClientCli, BadUsageExits2) {
  EXPECT_EQ(run_hbake("submit").code, 2);
  EXPECT_EQ(run_hbake("frobnicate").code, 2);
  EXPECT_EQ(run_hbake("fetch X --format jpeg").code, 2);
  const CliRun r = run_hbake("submit /nonexistent/h.png --server http://127.0.0.1:1");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "hbake: error: cannot open height map '/nonexistent/h.png'\n");
}

TEST(ClientCli, RefusedSpecExits2WithTheFieldAndServerErrorExits1) {
  FakeServer server;
  TempDir dir;
  write_text(dir.path() / "h.png", "png");
  server.submit_error = {
      422, error_body("invalid_spec", "borders: 'mirror' is not one of wrap, clamp", "borders")};
  const std::string args = "submit '" + (dir.path() / "h.png").string() + "' --borders mirror";
  CliRun r = run_hbake(args, "HBAKE_SERVER=" + server.url());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "hbake: error: borders: 'mirror' is not one of wrap, clamp\n");
  EXPECT_EQ(r.out, "");
  {
    auto lock = server.lock();
    EXPECT_EQ(json::parse(server.submit.spec_text)["borders"], "mirror");
    server.submit_error = {500, error_body("internal", "engine exploded", "")};
  }
  r = run_hbake(args + " --server " + server.url());
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "hbake: error: engine exploded\n");
}

// The spec flags are server/spec/spec_flags.hpp's (tests/spec_flags_test.cpp); here: submit sends
// the spec file with them laid over it, and a bad spec file is a usage error before any request.
TEST(ClientCli, SubmitSendsTheSpecFileWithTheFlagsOverIt) {
  FakeServer server;
  TempDir dir;
  write_text(dir.path() / "h.png", "png");
  write_text(dir.path() / "spec.json", R"({"quality": "draft", "horizon": {"steps": 64}})");
  const CliRun r = run_hbake("submit '" + (dir.path() / "h.png").string() + "' --spec '" +
                             (dir.path() / "spec.json").string() +
                             "' --algorithm march --max-distance 0.25 --horizon-azimuths 4"
                             " --format float --file png16 --bent-weighting uniform"
                             " --rnm-unshadowed --preview --channel R --device cpu --server " +
                             server.url());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, kJobId + "\n");
  auto lock = server.lock();
  EXPECT_EQ(
      json::parse(server.submit.spec_text),
      json({{"quality", "draft"},
            {"horizon",
             {{"steps", 64}, {"algorithm", "march"}, {"max_distance", 0.25}, {"map_azimuths", 4}}},
            {"format", {{"type", "float"}, {"file", "png16"}}},
            {"bent_normal", {{"weighting", "uniform"}}},
            {"rnm", {{"shadowed", false}}},
            {"preview", true},
            {"channel", "R"},
            {"device", "cpu"}}));
}

TEST(ClientCli, UnreadableOrNonJsonSpecFileExits2) {
  TempDir dir;
  write_text(dir.path() / "h.png", "png");
  write_text(dir.path() / "bad.json", "{not json");
  const std::string submit = "submit '" + (dir.path() / "h.png").string() + "' --spec '";
  const std::string closed = "' --server http://127.0.0.1:1";
  CliRun r = run_hbake(submit + (dir.path() / "bad.json").string() + closed);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err.rfind("hbake: error: spec file '" + (dir.path() / "bad.json").string() +
                            "' is not valid JSON: ",
                        0),
            0u)
      << r.err;
  r = run_hbake(submit + (dir.path() / "missing.json").string() + closed);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "hbake: error: cannot open spec file '" +
                       (dir.path() / "missing.json").string() + "'\n");
}

TEST(ClientCli, UnreachableServerExits3) {
  ClosedPort port;
  const CliRun r = run_hbake("status abc --server " + port.url());
  EXPECT_EQ(r.code, 3);
  EXPECT_EQ(r.err.rfind("hbake: error: cannot reach " + port.url(), 0), 0u) << r.err;
}

TEST(ClientCli, FailedJobExits1AndCanceledJobExits4) {
  FakeServer server;
  json failed = make_job("failed");
  failed["error"] = {
      {"code", "invalid_image"}, {"message", "texel (3, 4) is NaN"}, {"field", "height"}};
  server.jobs = {make_job("running", 0.2, "upload"), failed};
  server.sse_chunks = {"event: state\ndata: {\"state\": \"failed\"}\n\n"};
  CliRun r = run_hbake("watch " + kJobId + " --server " + server.url());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("hbake: error: job " + kJobId +
                       " failed: height: texel (3, 4) is NaN (invalid_image)\n"),
            std::string::npos)
      << r.err;
  {
    auto lock = server.lock();
    server.jobs = {make_job("canceled")};
  }
  r = run_hbake("--json watch " + kJobId + " --server " + server.url());
  EXPECT_EQ(r.code, 4);
  EXPECT_EQ(json::parse(r.out)["state"], "canceled");
  EXPECT_NE(r.err.find("hbake: job " + kJobId + " was canceled"), std::string::npos);
  // Fetching a canceled job says so with the same code.
  EXPECT_EQ(run_hbake("fetch " + kJobId + " --server " + server.url()).code, 4);
}

TEST(ClientCli, SubmitWaitOutPrintsProgressLinesAndFetches) {
  FakeServer server;
  TempDir dir;
  json done = succeeded_job_with(server, dir);
  server.jobs = {make_job("queued"), done};
  server.sse_chunks = {"event: state\ndata: {\"state\": \"running\"}\n\n", ": keepalive\n\n",
                       kProgress42, "event: state\ndata: {\"state\": \"succeeded\"}\n\n"};
  write_text(dir.path() / "h.png", "png");
  const fs::path out = dir.path() / "out";
  const CliRun r = run_hbake("submit '" + (dir.path() / "h.png").string() + "' --wait --out '" +
                                 out.string() + "' --depth 0.2 --priority 90",
                             "HBAKE_SERVER=" + server.url() + " HBAKE_TOKEN=tok");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, kJobId + "\n" + (out / "ao.exr").string() + "\n" +
                       (out / "normal.exr").string() + "\n" + (out / "job.json").string() + "\n");
  // Not a terminal: plain lines, no '\r' redraws.
  EXPECT_EQ(r.err, "queued\nrunning\nrunning horizon_integrate 42% (ETA 1.3 s)\nsucceeded\n");
  EXPECT_EQ(read_text(out / "ao.exr"), "EXR bytes of ao");
  EXPECT_EQ(json::parse(read_text(out / "job.json"))["state"], "succeeded");
  auto lock = server.lock();
  EXPECT_EQ(server.submit.authorization, "Bearer tok");
  EXPECT_EQ(json::parse(server.submit.spec_text), json({{"depth", 0.2}, {"priority", 90}}));
}

TEST(ClientCli, StatusListDevicesAndCancel) {
  FakeServer server;
  server.jobs = {make_job("running", 0.42, "horizon_integrate")};
  const std::string s = " --server " + server.url();
  CliRun r = run_hbake("status " + kJobId + s);
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("state     running\nprogress  42% horizon_integrate\n"), std::string::npos)
      << r.out;
  r = run_hbake("--json status " + kJobId + s);
  EXPECT_EQ(json::parse(r.out)["id"], kJobId);
  r = run_hbake("list --state running --limit 5" + s);
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find(kJobId), std::string::npos);
  {
    auto lock = server.lock();
    EXPECT_EQ(server.list_query, "running|5");
  }
  r = run_hbake("devices --server " + server.url() + "/");  // a trailing '/' is no prefix
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.out, "pocl:0\tcpu\tidle\tcpu\n");
  r = run_hbake("cancel " + kJobId + s);
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.out, kJobId + " canceled\n");
  {
    auto lock = server.lock();
    server.jobs = {make_job("succeeded")};
  }
  r = run_hbake("cancel " + kJobId + s);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "hbake: error: job already finished\n");
}

}  // namespace
