// The real daemon on a real PostgreSQL job store (`hbaked serve --store postgresql://...`): one
// server for the binary (pg_server.hpp), one database per test. A job submitted over HTTP bakes
// to the same bytes as the one-shot bake; the jobs stay across a restart; a bad or unreachable
// store stops the daemon with a clear message.
#include <gtest/gtest.h>

#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "daemon_fixture.hpp"
#include "pg_server.hpp"

namespace hbake {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
using test::read_file;

const std::string kRocks = std::string(HBAKE_EXAMPLES) + "/rocks.png";

hbake::testing::PgServer& server() {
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
      const std::string s = j.value("state", "");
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

TEST_F(Cluster, ADaemonOnPostgresBakesTheOneShotBytesAndKeepsItsJobsAcrossARestart) {
  auto& d = start("a");
  const json spec = {{"outputs", {"shadowed_normal", "ao"}}, {"quality", "draft"}};
  const auto r = submit(d, spec, read_file(kRocks));
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  const std::string id = json::parse(r->body)["id"];
  const json done = wait_final(d, id);
  ASSERT_EQ(done["state"], "succeeded") << done.dump();
  EXPECT_FALSE(fs::exists(dir_ / "a" / "jobs.sqlite"));  // the queue is the database

  const fs::path oneshot = dir_ / "oneshot";
  fs::create_directories(oneshot);
  std::ofstream(oneshot / "spec.json") << spec.dump();
  const auto [status, output] =
      hbaked("bake " + kRocks + " -q --spec " + (oneshot / "spec.json").string() + " --out " +
             oneshot.string());
  ASSERT_EQ(status, 0) << output;
  auto c = d.client();
  ASSERT_EQ(done["outputs"].size(), 2u);
  for (const auto& o : done["outputs"]) {
    const auto file = c.Get(o["url"].get<std::string>().c_str());
    ASSERT_TRUE(file && file->status == 200) << o.dump();
    EXPECT_EQ(file->body, read_file(oneshot / o["file"].get<std::string>())) << o["file"];
  }

  ASSERT_EQ(d.terminate(), 0);
  d.start();
  ASSERT_TRUE(d.wait_ready());
  const json again = get_job(d, id);
  EXPECT_EQ(again["state"], "succeeded");
  EXPECT_EQ(again["outputs"], done["outputs"]);
}

TEST_F(Cluster, AStoreThatIsNotThereStopsTheDaemonWithTheReason) {
  const std::string data = (dir_ / "var").string();
  auto [status, output] =
      hbaked("serve --listen 127.0.0.1:0 --data-dir " + data +
             " --store 'postgresql://hbake:pw@127.0.0.1:1/x?connect_timeout=2'");
  EXPECT_NE(status, 0);
  EXPECT_NE(output.find("cannot connect to 'postgresql://hbake:***@127.0.0.1:1/x"),
            std::string::npos)
      << output;
  std::tie(status, output) =
      hbaked("serve --listen 127.0.0.1:0 --data-dir " + data + " --store mysql://db");
  EXPECT_NE(status, 0);
  EXPECT_NE(output.find("--store is sqlite"), std::string::npos) << output;
}

// A database a newer hbaked migrated is refused by this one, changing nothing.
TEST_F(Cluster, ADatabaseFromANewerReleaseIsRefused) {
  {
    auto& d = start("a");
    ASSERT_EQ(d.terminate(), 0);
  }
  server().sql("UPDATE hbake_schema SET version = 99", db_);
  const auto [status, output] = hbaked("serve --listen 127.0.0.1:0 --data-dir " +
                                       (dir_ / "b").string() + " --store " + store_url());
  EXPECT_NE(status, 0);
  EXPECT_NE(output.find("has schema version 99; this hbaked reads up to"), std::string::npos)
      << output;
  EXPECT_EQ(server().scalar("SELECT version FROM hbake_schema", db_), 99);
}

}  // namespace
}  // namespace hbake
