// The real daemon on a real PostgreSQL job store (`hbaked serve --store postgresql://...`): one
// server for the binary (pg_server.hpp), one database per test. One daemon: a job submitted over
// HTTP bakes to the same bytes as the one-shot bake; the jobs stay across a restart; a bad or
// unreachable store stops the daemon with a clear message. A farm (daemons sharing the database
// and one data dir): 60 jobs each run exactly once; kill -9 of a daemon mid-job and another
// finishes it once the lease expires; a daemon stopped past its lease (SIGSTOP) has its late
// result refused, the new attempt's maps stand; a rolling restart fails no job; cancel, events
// and the device list reach across daemons.
#include "cluster_fixture.hpp"
#include "served_map.hpp"

namespace hbake {
namespace {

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
    test::expect_served_as_baked_alone(
        file->body, read_file(oneshot / o["file"].get<std::string>()), o["file"], id);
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

TEST_F(Cluster, RolesNeedASharedStoreAndSayWhatTheyDo) {
  const std::string serve = "serve --listen 127.0.0.1:0 --data-dir " + (dir_ / "var").string();
  auto [status, output] = hbaked(serve + " --role api");
  EXPECT_NE(status, 0);
  EXPECT_NE(output.find("needs a store the daemons share"), std::string::npos) << output;
  std::tie(status, output) = hbaked(serve + " --role boss --store " + store_url());
  EXPECT_NE(status, 0);
  EXPECT_NE(output.find("--role is all, api or worker"), std::string::npos) << output;
  std::tie(status, output) = hbaked(serve + " --role api --devices cpu --store " + store_url());
  EXPECT_NE(status, 0);
  EXPECT_NE(output.find("--role api runs no device"), std::string::npos) << output;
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

// Three daemons on one database and one data dir: 60 jobs submitted round-robin all succeed,
// each claimed exactly once (attempt 1), each job's maps the one-shot bake's bytes; the work is
// spread over the farm.
TEST_F(Cluster, ThreeDaemonsRunSixtyJobsEachExactlyOnce) {
  std::vector<test::Daemon*> farm;
  for (const char* name : {"a", "b", "c"}) farm.push_back(&member(name));
  const json spec = {{"outputs", {"shadowed_normal", "ao"}}, {"quality", "draft"}};
  std::vector<std::string> images;
  std::vector<std::map<std::string, std::string>> expected;
  for (std::uint32_t seed = 1; seed <= 3; ++seed) {
    images.push_back(test::png16_of(test::noise(48, 48, seed)));
    expected.push_back(oneshot(spec, images.back(), std::to_string(seed)));
  }
  std::vector<std::string> ids;
  for (int i = 0; i < 60; ++i) {
    const auto r = submit(*farm[static_cast<std::size_t>(i % 3)], spec, images[i % 3]);
    ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "no response");
    ids.push_back(json::parse(r->body)["id"]);
  }
  std::set<std::string> owners;
  for (int i = 0; i < 60; ++i) {
    // Status from a daemon other than the one that took the submission.
    test::Daemon& d = *farm[static_cast<std::size_t>((i + 1) % 3)];
    const json j = wait_final(d, ids[static_cast<std::size_t>(i)], 240);
    ASSERT_EQ(j["state"], "succeeded") << j.dump();
    EXPECT_EQ(j["attempts"], 1) << j.dump();
    expect_outputs(d, j, expected[static_cast<std::size_t>(i % 3)]);
    owners.insert(j["worker"].get<std::string>());
  }
  EXPECT_GE(owners.size(), 2u) << "one daemon ran every job";
  EXPECT_EQ(
      server().scalar("SELECT COUNT(*) FROM jobs WHERE state = 'succeeded' AND attempts = 1", db_),
      60);
}

// kill -9 of the daemon running a job: its heartbeat stops, and once the lease has passed
// another daemon re-queues the job and runs it (attempt 2) to the one-shot bytes.
TEST_F(Cluster, AKilledDaemonsJobIsFinishedByAnotherAfterTheLease) {
  auto& a = member("a");
  const std::string image = long_image(7);
  const auto r = submit(a, long_spec(), image);
  ASSERT_TRUE(r && r->status == 202);
  const std::string id = json::parse(r->body)["id"];
  ASSERT_TRUE(wait_for([&] { return get_job(a, id).value("state", "") == "running"; }, 60));
  auto& b = member("b");
  a.kill9();
  const auto killed_at = std::chrono::steady_clock::now();
  ASSERT_TRUE(wait_for([&] { return get_job(b, id).value("attempts", 0) == 2; }, 30));
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - killed_at).count();
  EXPECT_GE(took, 1.0);  // not before the lease (1.5 s) had nearly passed
  const json done = wait_final(b, id, 240);
  ASSERT_EQ(done["state"], "succeeded") << done.dump();
  EXPECT_EQ(done["attempts"], 2);
  EXPECT_TRUE(done["worker"].get<std::string>().ends_with("/" + std::to_string(b.pid())))
      << done.dump();
  expect_outputs(b, done, oneshot(long_spec(), image, "long"));
}

// A daemon stopped (SIGSTOP) past its lease loses its job to another; continued (SIGCONT), it is
// refused at its next write and drops the job: the record and the maps are the new attempt's.
TEST_F(Cluster, AStoppedDaemonsLateResultIsRefusedAndTheNewAttemptsMapsStand) {
  auto& a = member("a");
  const std::string image = long_image(11);
  const auto r = submit(a, long_spec(), image);
  ASSERT_TRUE(r && r->status == 202);
  const std::string id = json::parse(r->body)["id"];
  ASSERT_TRUE(wait_for([&] { return get_job(a, id).value("state", "") == "running"; }, 60));
  auto& b = member("b");
  ASSERT_EQ(::kill(a.pid(), SIGSTOP), 0);
  ASSERT_TRUE(wait_for([&] { return get_job(b, id).value("attempts", 0) == 2; }, 30));
  ASSERT_EQ(::kill(a.pid(), SIGCONT), 0);
  const json done = wait_final(b, id, 240);
  ASSERT_EQ(done["state"], "succeeded") << done.dump();
  EXPECT_EQ(done["attempts"], 2);
  EXPECT_TRUE(done["worker"].get<std::string>().ends_with("/" + std::to_string(b.pid())))
      << done.dump();
  // a is alive again and idle: its attempt was dropped, not finished, and left no folder.
  ASSERT_TRUE(wait_for(
      [&] {
        auto c = a.client();
        const auto d = c.Get("/v1/devices");
        return d && d->status == 200 && json::parse(d->body)["devices"][0]["state"] == "idle";
      },
      60));
  expect_outputs(b, done, oneshot(long_spec(), image, "long"));
  EXPECT_FALSE(fs::exists(dir_ / "farm" / "jobs" / id / "attempt-1"));
  EXPECT_FALSE(fs::exists(dir_ / "farm" / "jobs" / id / "attempt-2"));
  EXPECT_EQ(get_job(a, id)["attempts"], 2);
}

// SIGTERM each daemon of the farm in turn, starting it again before the next, while jobs run:
// every job succeeds (a drained job goes back to the queue, not to failed), and the restarts did
// interrupt running jobs (some needed a second attempt).
TEST_F(Cluster, ARollingRestartFailsNoJob) {
  std::vector<test::Daemon*> farm;
  for (const char* name : {"a", "b", "c"}) farm.push_back(&member(name, {"--drain-seconds", "0"}));
  json spec = long_spec();
  spec["horizon"]["directions"] = 192;  // about 1.5 s a job on the fast machine
  const std::string image = long_image(5);
  std::vector<std::string> ids;
  for (int i = 0; i < 9; ++i) {
    const auto r = submit(*farm[static_cast<std::size_t>(i % 3)], spec, image);
    ASSERT_TRUE(r && r->status == 202);
    ids.push_back(json::parse(r->body)["id"]);
  }
  ASSERT_TRUE(
      wait_for([&] { return get_job(*farm[0], ids[0]).value("state", "") == "running"; }, 60));
  for (auto* d : farm) {
    ASSERT_EQ(d->terminate(), 0);
    d->start();
    ASSERT_TRUE(d->wait_ready());
  }
  const auto expected = oneshot(spec, image, "rolling");
  int attempts = 0;
  for (const auto& id : ids) {
    const json j = wait_final(*farm[0], id, 300);
    EXPECT_EQ(j["state"], "succeeded") << j.dump();
    attempts += j.value("attempts", 0);
    if (j["state"] == "succeeded") expect_outputs(*farm[0], j, expected);
  }
  EXPECT_EQ(server().scalar("SELECT COUNT(*) FROM jobs WHERE state <> 'succeeded'", db_), 0);
  EXPECT_GT(attempts, 9) << "no restart interrupted a running job";
}

// An API daemon (--role api: no device) in front of a worker daemon (--role worker: no API): the
// job submitted to the first runs on the second; an event stream from the first shows its progress
// (from the store), /v1/devices on the first lists the second's device busy with it, and a DELETE
// on the first stops it on the second within about a second plus a chunk.
TEST_F(Cluster, CancelEventsAndDevicesReachAcrossDaemons) {
  auto& worker = member("worker", {"--role", "worker"});
  auto& api = member("api", {"--role", "api"});
  {
    // The worker answers health, not the API.
    auto c = worker.client();
    const auto jobs = c.Get("/v1/jobs");
    ASSERT_TRUE(jobs);
    EXPECT_EQ(jobs->status, 404);
    EXPECT_NE(jobs->body.find("--role worker"), std::string::npos) << jobs->body;
    EXPECT_EQ(c.Get("/readyz")->status, 200);
    EXPECT_EQ(c.Get("/metrics")->status, 200);
  }
  json spec = long_spec();
  spec["horizon"]["directions"] = 2048;  // a minute or more alone: it is canceled long before
  const auto r = submit(api, spec, test::png16_of(test::noise(512, 512, 3)));
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "");
  const std::string id = json::parse(r->body)["id"];

  std::vector<std::pair<std::string, json>> events;
  std::thread reader([&] { events = test::read_events(api, id); });
  // On every way out of the test (a failed ASSERT too): end the stream, then join its reader.
  struct JoinReader {
    std::thread& t;
    test::Daemon& api;
    ~JoinReader() {
      if (!t.joinable()) return;
      api.kill9();
      t.join();
    }
  } join_reader{reader, api};
  // Progress reaches the API daemon's stream from the store.
  ASSERT_TRUE(wait_for(
      [&] {
        const json j = get_job(api, id);
        return j.value("state", "") == "running" && j["progress"]["fraction"].get<double>() > 0;
      },
      120))
      << get_job(api, id).dump();
  const std::string worker_id = get_job(api, id)["worker"];
  EXPECT_TRUE(worker_id.ends_with("/" + std::to_string(worker.pid()))) << worker_id;
  std::string listing;
  auto lists_the_busy_device = [&] {
    auto c = api.client();
    const auto d = c.Get("/v1/devices");
    if (!d || d->status != 200) return false;
    listing = d->body;
    const json devices = json::parse(d->body)["devices"];
    for (const auto& dev : devices) {
      const std::string w = dev.value("worker", "");
      if (w == worker_id && dev["state"] == "busy" && dev["job"] == id &&
          dev["qualified_id"] == w.substr(0, w.rfind('/')) + "/" + dev.value("id", ""))
        return true;
    }
    return false;
  };
  EXPECT_TRUE(wait_for(lists_the_busy_device, 30))
      << "the API daemon does not list the worker's busy device: " << listing << " job "
      << get_job(api, id).dump();
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));  // let a few progress writes pass

  auto c = api.client();
  const auto canceled_at = std::chrono::steady_clock::now();
  const auto del = c.Delete(("/v1/jobs/" + id).c_str());
  ASSERT_TRUE(del && del->status == 200) << (del ? del->body : "");
  ASSERT_TRUE(wait_for([&] { return get_job(api, id).value("state", "") == "canceled"; }, 30));
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - canceled_at).count();
  EXPECT_LT(took, 6.0) << "the worker took " << took << " s to stop";
  std::printf(
      "cancel through the API daemon: the job on the worker daemon was canceled %.2f s "
      "after the DELETE\n",
      took);
  reader.join();
  ASSERT_GE(events.size(), 3u);
  EXPECT_EQ(events.front().first, "state");
  EXPECT_EQ(events.back().first, "state");
  EXPECT_EQ(events.back().second["state"], "canceled");
  int progress = 0;
  bool running = false;
  double last = -1;
  for (const auto& [event, data] : events) {
    if (event == "state" && data["state"] == "running") running = true;
    if (event != "progress") continue;
    ++progress;
    EXPECT_TRUE(running);
    EXPECT_GE(data["fraction"].get<double>(), last);
    last = data["fraction"];
  }
  EXPECT_GE(progress, 2) << "the stream showed no progress of the job on the other daemon";
  EXPECT_TRUE(get_job(api, id)["outputs"].empty());
  EXPECT_FALSE(fs::exists(dir_ / "farm" / "jobs" / id / "out"));
}

// Tokens of a farm live in its database: one created with `hbaked token create --store` opens
// every daemon of the farm, and one revoked there is refused by every daemon within seconds.
TEST_F(Cluster, TokensLiveInTheFarmsDatabase) {
  const std::string data = (dir_ / "farm").string();
  auto [status, token] = hbaked("token create --data-dir " + data + " --store " + store_url() +
                                " --name farm --scope submit");
  ASSERT_EQ(status, 0) << token;
  token = token.substr(token.find("hbk_"));
  token = token.substr(0, token.find_first_of("\r\n"));
  EXPECT_FALSE(fs::exists(dir_ / "farm" / "tokens.sqlite"));
  std::vector<test::Daemon*> farm;
  for (const char* name : {"a", "b"}) farm.push_back(&member(name, {"--auth", "token"}));
  const httplib::Headers bearer = {{"Authorization", "Bearer " + token}};
  for (auto* d : farm) {
    auto c = d->client();
    const auto ok = c.Get("/v1/jobs", bearer);
    ASSERT_TRUE(ok);
    EXPECT_EQ(ok->status, 200) << ok->body;
    EXPECT_EQ(c.Get("/v1/jobs", {{"Authorization", "Bearer hbk_wrong"}})->status, 401);
  }
  const auto listed = hbaked("token list --json --data-dir " + data + " --store " + store_url());
  EXPECT_NE(listed.second.find("\"name\": \"farm\""), std::string::npos) << listed.second;
  ASSERT_EQ(hbaked("token revoke farm --data-dir " + data + " --store " + store_url()).first, 0);
  for (auto* d : farm)
    EXPECT_TRUE(wait_for(
        [&] {
          auto c = d->client();
          const auto r = c.Get("/v1/jobs", bearer);
          return r && r->status == 401;
        },
        10))
        << "a revoked token still opens a daemon of the farm";
}

// A daemon of a farm takes a job for a device it lacks when another live daemon of the farm has
// it (by kind, id or farm-wide name "host/id", as that daemon's heartbeat lists its devices),
// and lists that device; a device id nobody in the farm has is refused (503 no_device) listing
// the farm's devices; a kind nobody has now is queued with a warning, for a worker that joins.
TEST_F(Cluster, ASubmissionForAnotherMachinesDeviceIsTakenAndListed) {
  auto& cpu = member("cpu");
  {
    const auto early = submit(cpu, {{"outputs", {"normal"}}, {"device", "gpu"}},
                              test::png16_of(test::noise(32, 32, 2)));
    ASSERT_TRUE(early);
    ASSERT_EQ(early->status, 202) << early->body;
    const json job = json::parse(early->body);
    ASSERT_EQ(job["warnings"].size(), 1u) << early->body;
    EXPECT_EQ(job["warnings"][0].get<std::string>().rfind("no live worker has a gpu now", 0), 0u)
        << early->body;
    EXPECT_EQ(get_job(cpu, job["id"])["warnings"], job["warnings"]);
    EXPECT_EQ(get_job(cpu, job["id"])["state"], "queued");
  }
  // A GPU machine of the farm, as its heartbeat would describe it (fresh for the whole test).
  server().sql(
      "INSERT INTO workers (id, info, started_at, heartbeat_at) VALUES ('gpuhost/42',"
      " '{\"devices\":[{\"id\":\"cuda:0\",\"kind\":\"gpu\",\"name\":\"a GPU\","
      "\"ready\":true,\"job\":\"\"}]}', '2026-12-17T00:00:00.000Z', now() + interval '1 hour')",
      db_);
  const std::string image = test::png16_of(test::noise(32, 32, 1));
  for (const char* device : {"gpu", "cuda:0", "gpuhost/cuda:0"}) {
    json spec = {{"outputs", {"normal"}}, {"device", device}};
    const auto r = submit(cpu, spec, image);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 202) << device << ": " << r->body;
    if (r->status == 202) {
      const std::string id = json::parse(r->body)["id"];
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      EXPECT_EQ(get_job(cpu, id)["state"], "queued") << "the CPU daemon took a GPU job";
    }
  }
  for (const char* device : {"tpu", "otherhost/cuda:0"}) {
    const auto r = submit(cpu, {{"outputs", {"normal"}}, {"device", device}}, image);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 503) << device << ": " << r->body;
    EXPECT_NE(r->body.find("or in the farm"), std::string::npos) << r->body;
    EXPECT_NE(r->body.find("cuda:0 (gpu, gpuhost/42)"), std::string::npos) << r->body;
    EXPECT_NE(r->body.find(" (cpu, "), std::string::npos) << r->body;
  }
  auto c = cpu.client();
  const json devices = json::parse(c.Get("/v1/devices")->body)["devices"];
  bool listed = false;
  for (const auto& d : devices)
    listed = listed || (d["qualified_id"] == "gpuhost/cuda:0" && d["worker"] == "gpuhost/42" &&
                        d["state"] == "idle");
  EXPECT_TRUE(listed) << devices.dump();
}

}  // namespace
}  // namespace hbake
