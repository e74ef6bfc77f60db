// Faults the farm's database brings (issue 29): PostgreSQL stopped or its postmaster killed while a
// daemon bakes, claims and finishes, then started again. Every job ends exactly once, with its
// files, on its first attempt; the end a daemon could not record while the database was away
// lands once it is back; no attempt folder is left; /readyz is ready again within seconds.
#include "cluster_fixture.hpp"

namespace hbake {
namespace {

enum class Outage { stop, kill };

class ClusterFaults : public Cluster, public ::testing::WithParamInterface<Outage> {
 protected:
  void SetUp() override {
    Cluster::SetUp();
    // The test server runs without synchronous commit for speed; a killed postmaster would then
    // lose the last commits, which a real server (and this database from here on) keeps.
    server().sql("ALTER DATABASE " + db_ + " SET synchronous_commit = on");
  }
  void TearDown() override {
    if (down_) server().restart();  // the next test needs its database
    Cluster::TearDown();
  }
  void take_the_database_away() {
    if (GetParam() == Outage::stop)
      server().stop("fast");
    else
      server().kill_postmaster();
    down_ = true;
  }
  void bring_it_back() {
    server().restart();
    down_ = false;
  }
  // The attempt folders under the data dir's job folders.
  std::vector<fs::path> attempt_folders(const fs::path& data_dir) const {
    std::vector<fs::path> out;
    for (const auto& job : fs::directory_iterator(data_dir / "jobs"))
      for (const auto& e : fs::directory_iterator(job.path()))
        if (e.path().filename().string().rfind("attempt-", 0) == 0) out.push_back(e.path());
    return out;
  }

  bool down_ = false;
};

TEST_P(ClusterFaults, AnEndRecordedWhileTheDatabaseWasAwayLandsOnceItIsBack) {
  auto& d = start("d");
  const auto r = submit(d, long_spec(), long_image(7));
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "no answer");
  const std::string baking = json::parse(r->body)["id"];
  // Two more, queued behind it: claimed while the database is away, or after.
  std::vector<std::string> queued;
  for (std::uint32_t seed : {1u, 2u}) {
    const auto q = submit(d, {{"outputs", {"normal", "ao"}}, {"quality", "draft"}},
                          test::png16_of(test::noise(64, 64, seed)));
    ASSERT_TRUE(q && q->status == 202);
    queued.push_back(json::parse(q->body)["id"]);
  }
  ASSERT_TRUE(wait_for(
      [&] { return get_job(d, baking).is_object() && get_job(d, baking)["state"] == "running"; },
      60));

  take_the_database_away();
  // The bake goes on without the database; once its manifest is written the worker is trying to
  // record the end.
  const fs::path manifest = dir_ / "d" / "jobs" / baking / "attempt-1" / "manifest.json";
  ASSERT_TRUE(wait_for([&] { return fs::exists(manifest); }, 180)) << "the bake did not end";
  auto c = d.client();
  const auto not_ready = c.Get("/readyz");
  ASSERT_TRUE(not_ready);
  EXPECT_EQ(not_ready->status, 503);
  std::this_thread::sleep_for(std::chrono::seconds(2));  // a few failed tries

  bring_it_back();
  const auto back = std::chrono::steady_clock::now();
  ASSERT_TRUE(wait_for(
      [&] {
        const auto ready = d.client().Get("/readyz");
        return ready && ready->status == 200;
      },
      30));
  const double ready_after =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - back).count();
  std::printf("/readyz ready %.2f s after the database was back\n", ready_after);
  EXPECT_LT(ready_after, 10.0);

  for (const std::string& id : std::vector<std::string>{baking, queued[0], queued[1]}) {
    const json job = wait_final(d, id);
    EXPECT_EQ(job.value("state", ""), "succeeded") << job.dump();
    EXPECT_EQ(job.value("attempts", 0), 1) << job.dump();
    ASSERT_FALSE(job["outputs"].empty()) << job.dump();
    for (const auto& o : job["outputs"]) {
      const auto file = d.client().Get(o["url"].get<std::string>().c_str());
      ASSERT_TRUE(file);
      EXPECT_EQ(file->status, 200) << o.dump();
      EXPECT_EQ(file->body.size(), o["bytes"].get<std::size_t>()) << o.dump();
    }
  }
  EXPECT_TRUE(attempt_folders(dir_ / "d").empty());
}

INSTANTIATE_TEST_SUITE_P(Outages, ClusterFaults, ::testing::Values(Outage::stop, Outage::kill),
                         [](const auto& info) {
                           return std::string(info.param == Outage::stop ? "Stopped" : "Killed");
                         });

}  // namespace
}  // namespace hbake
