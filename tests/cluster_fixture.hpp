// The cluster tests' fixture (cluster_test.cpp, cluster_faults_test.cpp, one binary): one
// PostgreSQL server for the binary (pg_server.hpp), one database and one scratch folder per test,
// daemons on it, and the helpers the tests share (submit, wait, the one-shot bake's bytes).
#pragma once

#include <gtest/gtest.h>
#include <signal.h>

#include <atomic>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "daemon_fixture.hpp"
#include "pg_server.hpp"
#include "png_input.hpp"
#include "served_map.hpp"
#include "test_maps.hpp"

namespace hbake {

using nlohmann::json;
namespace fs = std::filesystem;
using test::read_file;

inline const std::string kRocks = std::string(HBAKE_EXAMPLES) + "/rocks.png";

inline hbake::testing::PgServer& server() {
  static hbake::testing::PgServer s;
  return s;
}

class Cluster : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = fs::temp_directory_path() / ("hbake-cluster-" + std::to_string(::getpid()) + "-" + test);
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    db_ = "c_";
    for (const char ch : test) {
      const auto c = static_cast<unsigned char>(ch);
      db_ += std::isalnum(c) ? static_cast<char>(std::tolower(c)) : '_';
    }
    db_ = db_.substr(0, 60);
    server().drop_database(db_);
    server().create_database(db_);
  }
  void TearDown() override {
    daemons_.clear();
    server().drop_database(db_);
    fs::remove_all(dir_);
  }
  std::string store_url() const { return server().url(db_); }
  // A daemon on the test's database with its own data dir `name`.
  test::Daemon& start(const std::string& name, std::vector<std::string> extra = {}) {
    extra.insert(extra.begin(), {"--store", store_url()});
    daemons_.push_back(std::make_unique<test::Daemon>(dir_ / name, std::move(extra)));
    EXPECT_TRUE(daemons_.back()->wait_ready()) << name;
    return *daemons_.back();
  }
  // A farm member: the shared data dir, its own port file, a short lease (the defaults are 2 s
  // and 10 s; the tests shorten them to keep their waits short).
  test::Daemon& member(const std::string& name, std::vector<std::string> extra = {}) {
    extra.insert(extra.end(), {"--port-file", (dir_ / (name + ".port")).string(),
                               "--heartbeat-seconds", "0.25", "--lease-seconds", "1.5"});
    return start("farm", std::move(extra));
  }

  // A job that keeps a worker busy for seconds, progress written as it goes: on a 512 x 512
  // map about 3 s on a fast 2-core machine (AVX-512 PoCL), 20 s on a slow one. (96 directions on
  // 256 x 256 took 0.2 s on the fast one: the job could end before the test stopped its daemon.)
  static json long_spec() {
    return {{"outputs", {"shadowed_normal"}},
            {"quality", "custom"},
            {"horizon", {{"algorithm", "march"}, {"directions", 384}, {"steps", 64}}}};
  }
  static std::string long_image(std::uint32_t seed) {
    return test::png16_of(test::noise(512, 512, seed));
  }
  bool wait_for(const std::function<bool()>& done, double seconds) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < deadline) {
      if (done()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(25));
    }
    return done();
  }
  // The one-shot bake's bytes of `spec` on `image`, by output file name.
  std::map<std::string, std::string> oneshot(const json& spec, const std::string& image,
                                             const std::string& name) {
    const fs::path dir = dir_ / ("oneshot-" + name);
    fs::create_directories(dir);
    // Named as submit() uploads it: the files name their input (hbake:input).
    std::ofstream(dir / "rocks.png", std::ios::binary) << image;
    std::ofstream(dir / "spec.json") << spec.dump();
    const auto [status, output] = hbaked("bake " + (dir / "rocks.png").string() + " -q --spec " +
                                         (dir / "spec.json").string() + " --out " + dir.string());
    EXPECT_EQ(status, 0) << output;
    std::map<std::string, std::string> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".exr") files[e.path().filename()] = read_file(e.path());
    return files;
  }
  static void expect_outputs(test::Daemon& d, const json& job,
                             const std::map<std::string, std::string>& expected) {
    auto c = d.client();
    ASSERT_EQ(job["outputs"].size(), expected.size()) << job.dump();
    for (const auto& o : job["outputs"]) {
      const auto file = c.Get(o["url"].get<std::string>().c_str());
      ASSERT_TRUE(file && file->status == 200) << o.dump();
      const auto want = expected.find(o["file"].get<std::string>());
      ASSERT_NE(want, expected.end()) << o["file"];
      test::expect_served_as_baked_alone(file->body, want->second, o["file"], job["id"]);
    }
  }
  static httplib::Result submit(test::Daemon& d, const json& spec, const std::string& image) {
    auto c = d.client();
    const httplib::MultipartFormDataItems items = {{"spec", spec.dump(), "", "application/json"},
                                                   {"height", image, "rocks.png", "image/png"}};
    return c.Post("/v1/jobs", items);
  }
  static json get_job(test::Daemon& d, const std::string& id) {
    auto c = d.client();
    const auto r = c.Get(("/v1/jobs/" + id).c_str());
    return r && r->status == 200 ? json::parse(r->body) : json();
  }
  static json wait_final(test::Daemon& d, const std::string& id, double seconds = 120) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < deadline) {
      const json j = get_job(d, id);
      const std::string s = j.is_object() ? j.value("state", "") : "";  // 503: the store is away
      if (s == "succeeded" || s == "failed" || s == "canceled") return j;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return get_job(d, id);
  }
  // `hbaked ARGS` to the end: exit status and output.
  std::pair<int, std::string> hbaked(const std::string& args) {
    const fs::path log = dir_ / "hbaked-command.log";
    const int status = std::system(
        ("timeout 60 " + std::string(HBAKE_HBAKED) + " " + args + " > " + log.string() + " 2>&1")
            .c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read_file(log)};
  }

  fs::path dir_;
  std::string db_;
  std::vector<std::unique_ptr<test::Daemon>> daemons_;
};

}  // namespace hbake
