// The job store's contract (job_store.hpp), the same tests on every backend: claim order and
// device constraints, idempotency within a tenant, attempt numbers and their fencing, the
// finished stage, paging, counts, cancel, restore, revisions, reopening, a newer schema refused,
// health, and concurrent claims from two connections.
#include "job_store_contract.hpp"

#include <atomic>
#include <set>
#include <thread>
#include <vector>

#include "bake/plan_json.hpp"
#include "common/error.hpp"
#include "service/job_view.hpp"

namespace hbake::store {
namespace {

using nlohmann::json;

TEST_P(JobStoreContract, ClaimsHighestPriorityFirstThenOldest) {
  const auto owned = open();
  JobStore& store = *owned;
  for (const auto& [id, priority] :
       std::vector<std::pair<std::string, int>>{{"a", 50}, {"b", 90}, {"c", 50}, {"d", 10}})
    store.insert_or_get(make_job(id, priority));
  std::vector<std::string> order;
  while (auto job = store.claim_next("host/1/pocl:0", "pocl:0", "cpu")) {
    EXPECT_EQ(job->state, JobState::running);
    EXPECT_EQ(job->device, "pocl:0");
    EXPECT_EQ(job->owner, "host/1/pocl:0");
    order.push_back(job->id);
  }
  EXPECT_EQ(order, (std::vector<std::string>{"b", "a", "c", "d"}));
  const auto b = store.get("b");
  ASSERT_TRUE(b);
  EXPECT_EQ(b->state, JobState::running);
  EXPECT_EQ(b->owner, "host/1/pocl:0");
  EXPECT_FALSE(b->started_at.empty());
}

TEST_P(JobStoreContract, ClaimHonoursTheDeviceConstraint) {
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("gpu-only", 90, "gpu"));
  store.insert_or_get(make_job("this-device", 50, "pocl:1"));
  EXPECT_FALSE(store.claim_next("w", "pocl:0", "cpu"));
  const auto by_id = store.claim_next("w", "pocl:1", "cpu");
  ASSERT_TRUE(by_id);
  EXPECT_EQ(by_id->id, "this-device");
  const auto by_kind = store.claim_next("w", "cuda:0", "gpu");
  ASSERT_TRUE(by_kind);
  EXPECT_EQ(by_kind->id, "gpu-only");
  // A farm-wide name ("host/device") picks one machine's device.
  store.insert_or_get(make_job("on-b", 50, "hostb/pocl:0"));
  EXPECT_FALSE(store.claim_next("hosta/1/pocl:0", "pocl:0", "cpu"));
  const auto on_b = store.claim_next("hostb/7/pocl:0", "pocl:0", "cpu");
  ASSERT_TRUE(on_b);
  EXPECT_EQ(on_b->id, "on-b");
  EXPECT_EQ(qualified_device("hostb/7/pocl:0", "pocl:0"), "hostb/pocl:0");
  EXPECT_EQ(qualified_device("hostb/7", "cuda:1"), "hostb/cuda:1");
}

TEST_P(JobStoreContract, IdempotencyKeyReturnsTheFirstJob) {
  const auto owned = open();
  JobStore& store = *owned;
  const JobRecord first = store.insert_or_get(make_job("first", 50, "any", "key-1"));
  EXPECT_EQ(first.id, "first");
  EXPECT_GT(first.seq, 0);
  const JobRecord again = store.insert_or_get(make_job("second", 70, "any", "key-1"));
  EXPECT_EQ(again.id, "first");
  EXPECT_EQ(again.request_hash, "hash-of-first");
  EXPECT_FALSE(store.get("second"));
  const auto found = store.find_by_idempotency_key("key-1", "");
  ASSERT_TRUE(found);
  EXPECT_EQ(found->id, "first");
  EXPECT_FALSE(store.find_by_idempotency_key("key-2", ""));
  // Jobs without a key never collide with each other.
  store.insert_or_get(make_job("no-key-1"));
  store.insert_or_get(make_job("no-key-2"));
  EXPECT_EQ(store.count(JobState::queued, std::nullopt), 3);
}

// Tenants share the queue but not keys, listings or counts.
TEST_P(JobStoreContract, TenantsHaveTheirOwnKeysListingsAndCounts) {
  const auto owned = open();
  JobStore& store = *owned;
  JobRecord a = make_job("a1", 50, "any", "same-key");
  a.tenant = "studio-a";
  JobRecord b = make_job("b1", 50, "any", "same-key");
  b.tenant = "studio-b";
  EXPECT_EQ(store.insert_or_get(a).id, "a1");
  EXPECT_EQ(store.insert_or_get(b).id, "b1");  // the same key in another tenant: a new job
  JobRecord a2 = make_job("a2");
  a2.tenant = "studio-a";
  store.insert_or_get(a2);
  EXPECT_EQ(store.get("b1")->tenant, "studio-b");
  EXPECT_EQ(store.find_by_idempotency_key("same-key", "studio-a")->id, "a1");
  EXPECT_EQ(store.find_by_idempotency_key("same-key", "studio-b")->id, "b1");
  EXPECT_FALSE(store.find_by_idempotency_key("same-key", ""));
  auto ids = [](const std::vector<JobRecord>& v) {
    std::vector<std::string> out;
    for (const auto& j : v) out.push_back(j.id);
    return out;
  };
  EXPECT_EQ(ids(store.list(std::nullopt, 10, 0, std::string("studio-a"))),
            (std::vector<std::string>{"a2", "a1"}));
  EXPECT_EQ(ids(store.list(std::nullopt, 10, 0, std::nullopt)),
            (std::vector<std::string>{"a2", "b1", "a1"}));
  EXPECT_TRUE(store.list(std::nullopt, 10, 0, std::string("nobody")).empty());
  EXPECT_EQ(store.count(JobState::queued, std::string("studio-a")), 2);
  EXPECT_EQ(store.count(JobState::queued, std::string("studio-b")), 1);
  EXPECT_EQ(store.count(JobState::queued, std::nullopt), 3);
}

TEST_P(JobStoreContract, AttemptNumbersGrowWithEachClaim) {
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("j"));
  const auto one = store.claim_next("w1", "pocl:0", "cpu");
  ASSERT_TRUE(one);
  EXPECT_EQ(one->attempts, 1);
  ASSERT_TRUE(store.requeue("j", 1));
  const auto requeued = store.get("j");
  EXPECT_EQ(requeued->state, JobState::queued);
  EXPECT_EQ(requeued->owner, "");
  const auto two = store.claim_next("w2", "pocl:0", "cpu");
  ASSERT_TRUE(two);
  EXPECT_EQ(two->attempts, 2);
  EXPECT_EQ(two->owner, "w2");
  // A restart puts running jobs back; the next claim is attempt 3.
  EXPECT_EQ(store.requeue_lost(std::chrono::milliseconds(0), 3).size(), 1u);
  const auto three = store.claim_next("w3", "pocl:0", "cpu");
  ASSERT_TRUE(three);
  EXPECT_EQ(three->attempts, 3);
  EXPECT_EQ(store.get("j")->attempts, 3);
}

TEST_P(JobStoreContract, StaleAttemptIsRefusedAndChangesNothing) {
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("j"));
  ASSERT_TRUE(store.claim_next("old", "pocl:0", "cpu"));
  ASSERT_TRUE(store.requeue("j", 1));
  ASSERT_TRUE(store.claim_next("new", "pocl:1", "cpu"));
  ASSERT_TRUE(store.update_progress("j", 2, 0.25, "normals", 3.0));
  const JobRecord before = *store.get("j");

  EXPECT_FALSE(store.update_progress("j", 1, 0.9, "horizon_integrate", 1.0));
  EXPECT_FALSE(store.finish("j", 1, JobState::succeeded, json::array({{{"name", "bake"}}}),
                            json::array({{{"map", "normal"}}}), nullptr));
  EXPECT_FALSE(store.finish("j", 1, JobState::failed, json::array(), json::array(),
                            {{"code", "device"}, {"message", "late"}}));
  EXPECT_FALSE(store.requeue("j", 1));
  EXPECT_FALSE(store.update_progress("j", 3, 0.9, "future", 1.0));  // not claimed yet either

  const JobRecord after = *store.get("j");
  EXPECT_EQ(after.state, JobState::running);
  EXPECT_EQ(after.attempts, 2);
  EXPECT_EQ(after.owner, "new");
  EXPECT_EQ(after.device, "pocl:1");
  EXPECT_EQ(after.progress, before.progress);
  EXPECT_EQ(after.stage, "normals");
  EXPECT_EQ(after.eta_seconds, 3.0);
  EXPECT_EQ(after.finished_at, "");
  EXPECT_EQ(after.outputs, json::array());
  EXPECT_EQ(after.stages, json::array());
  EXPECT_TRUE(after.error.is_null());

  // The current attempt finishes once; after that it no longer runs, so it is refused too.
  EXPECT_TRUE(store.finish("j", 2, JobState::canceled, json::array(), json::array(), nullptr));
  EXPECT_FALSE(store.finish("j", 2, JobState::succeeded, json::array(), json::array(), nullptr));
  EXPECT_FALSE(store.update_progress("j", 2, 0.5, "normals", 1.0));
  EXPECT_FALSE(store.requeue("j", 2));
  EXPECT_EQ(store.get("j")->state, JobState::canceled);
}

TEST_P(JobStoreContract, QueuedJobIsNotRunningUnderAnyAttempt) {
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("j"));
  EXPECT_FALSE(store.update_progress("j", 0, 0.5, "normals", 1.0));
  EXPECT_FALSE(store.finish("j", 0, JobState::succeeded, json::array(), json::array(), nullptr));
  EXPECT_FALSE(store.requeue("j", 0));
  EXPECT_FALSE(store.finish("missing", 1, JobState::failed, json::array(), json::array(), nullptr));
  const JobRecord j = *store.get("j");
  EXPECT_EQ(j.state, JobState::queued);
  EXPECT_EQ(j.progress, 0.0);
  EXPECT_EQ(j.stage, "");
}

TEST_P(JobStoreContract, FinishWantsAFinalState) {
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("j"));
  ASSERT_TRUE(store.claim_next("w", "pocl:0", "cpu"));
  try {
    (void)store.finish("j", 1, JobState::queued, json::array(), json::array(), nullptr);
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::internal);
  }
  EXPECT_EQ(store.get("j")->state, JobState::running);
}

TEST_P(JobStoreContract, SucceededJobSaysStageDone) {
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("ok"));
  store.insert_or_get(make_job("bad"));
  ASSERT_TRUE(store.claim_next("w", "pocl:0", "cpu"));
  ASSERT_TRUE(store.update_progress("ok", 1, 0.6, "normals", 2.0));
  const json stages = json::array({{{"name", "normals"}, {"seconds", 0.5}}});
  const json outputs = json::array({{{"map", "normal"}, {"file", "normal.exr"}}});
  ASSERT_TRUE(store.finish("ok", 1, JobState::succeeded, stages, outputs, nullptr));
  const JobRecord ok = *store.get("ok");
  EXPECT_EQ(ok.state, JobState::succeeded);
  EXPECT_EQ(ok.stage, "done");
  EXPECT_EQ(ok.progress, 1.0);
  EXPECT_EQ(ok.eta_seconds, -1.0);
  EXPECT_FALSE(ok.finished_at.empty());
  EXPECT_EQ(ok.stages, stages);
  EXPECT_EQ(ok.outputs, outputs);
  EXPECT_EQ(ok.owner, "w");  // the last holder stays on record
  EXPECT_EQ(service::to_api_json(ok)["progress"]["stage"], "done");

  // A failed job keeps the stage it failed in.
  ASSERT_TRUE(store.claim_next("w", "pocl:0", "cpu"));
  ASSERT_TRUE(store.update_progress("bad", 1, 0.3, "horizon_integrate", 2.0));
  const json error = {{"code", "device"}, {"message", "CL_OUT_OF_RESOURCES"}};
  ASSERT_TRUE(store.finish("bad", 1, JobState::failed, json::array(), json::array(), error));
  const JobRecord bad = *store.get("bad");
  EXPECT_EQ(bad.state, JobState::failed);
  EXPECT_EQ(bad.stage, "horizon_integrate");
  EXPECT_EQ(bad.progress, 0.3);
  EXPECT_EQ(bad.error, error);
}

TEST_P(JobStoreContract, ListPagesNewestFirstAndFiltersByState) {
  const auto owned = open();
  JobStore& store = *owned;
  for (const char* id : {"a", "b", "c", "d", "e"}) store.insert_or_get(make_job(id));
  auto ids = [](const std::vector<JobRecord>& jobs) {
    std::vector<std::string> out;
    for (const auto& j : jobs) out.push_back(j.id);
    return out;
  };
  const auto page1 = store.list(std::nullopt, 2, 0, std::nullopt);
  EXPECT_EQ(ids(page1), (std::vector<std::string>{"e", "d"}));
  const auto page2 = store.list(std::nullopt, 2, page1.back().seq, std::nullopt);
  EXPECT_EQ(ids(page2), (std::vector<std::string>{"c", "b"}));
  const auto page3 = store.list(std::nullopt, 2, page2.back().seq, std::nullopt);
  EXPECT_EQ(ids(page3), (std::vector<std::string>{"a"}));
  EXPECT_TRUE(store.list(std::nullopt, 2, page3.back().seq, std::nullopt).empty());

  ASSERT_TRUE(store.claim_next("w", "pocl:0", "cpu"));  // a, the oldest
  EXPECT_EQ(ids(store.list(JobState::running, 10, 0, std::nullopt)),
            (std::vector<std::string>{"a"}));
  EXPECT_EQ(ids(store.list(JobState::queued, 10, 0, std::nullopt)),
            (std::vector<std::string>{"e", "d", "c", "b"}));
  EXPECT_TRUE(store.list(JobState::failed, 10, 0, std::nullopt).empty());
}

TEST_P(JobStoreContract, CountsEveryState) {
  const auto owned = open();
  JobStore& store = *owned;
  for (const char* id : {"a", "b", "c", "d", "e", "f"}) store.insert_or_get(make_job(id));
  ASSERT_TRUE(store.claim_next("w", "pocl:0", "cpu"));  // a
  ASSERT_TRUE(store.claim_next("w", "pocl:0", "cpu"));  // b
  ASSERT_TRUE(store.claim_next("w", "pocl:0", "cpu"));  // c
  ASSERT_TRUE(store.finish("a", 1, JobState::succeeded, json::array(), json::array(), nullptr));
  ASSERT_TRUE(store.finish("b", 1, JobState::failed, json::array(), json::array(), nullptr));
  ASSERT_TRUE(store.cancel_queued("f"));
  const auto counts = store.counts();
  EXPECT_EQ(counts.at(JobState::queued), 2);  // d, e
  EXPECT_EQ(counts.at(JobState::running), 1);
  EXPECT_EQ(counts.at(JobState::succeeded), 1);
  EXPECT_EQ(counts.at(JobState::failed), 1);
  EXPECT_EQ(counts.at(JobState::canceled), 1);
  EXPECT_EQ(store.count(JobState::queued, std::nullopt), 2);
  EXPECT_EQ(store.count(JobState::canceled, std::nullopt), 1);
}

TEST_P(JobStoreContract, CancelQueuedCancelsOnlyQueuedJobs) {
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("running"));
  store.insert_or_get(make_job("queued"));
  ASSERT_TRUE(store.claim_next("w", "pocl:0", "cpu"));
  const auto canceled = store.cancel_queued("queued");
  ASSERT_TRUE(canceled);
  EXPECT_EQ(canceled->state, JobState::canceled);
  EXPECT_FALSE(canceled->finished_at.empty());
  const auto still = store.cancel_queued("running");
  ASSERT_TRUE(still);
  EXPECT_EQ(still->state, JobState::running);
  EXPECT_FALSE(store.cancel_queued("missing"));
  EXPECT_FALSE(store.claim_next("w", "pocl:0", "cpu"));
}

TEST_P(JobStoreContract, JobsSurviveReopening) {
  {
    const auto first = open();
    first->insert_or_get(make_job("j", 70, "cpu", "key"));
    ASSERT_TRUE(first->claim_next("w", "pocl:0", "cpu"));
  }
  const auto owned = open();
  JobStore& store = *owned;
  const auto j = store.get("j");
  ASSERT_TRUE(j);
  EXPECT_EQ(j->state, JobState::running);
  EXPECT_EQ(j->priority, 70);
  EXPECT_EQ(j->device_constraint, "cpu");
  EXPECT_EQ(j->idempotency_key, "key");
  EXPECT_EQ(j->input["filename"], "j.png");
  EXPECT_EQ(j->owner, "w");
  EXPECT_EQ(backend().schema_version(), backend().current_version());
}

// The record carries the typed spec and plan made at submission (issue 26): what the worker
// runs is the plan the submission made with the map's facts, read back field for field.
TEST_P(JobStoreContract, KeepsTheTypedSpecAndPlan) {
  JobRecord job = make_job("typed");
  job.spec = parse_spec(
      {{"outputs", {"shadowed_normal", "ao"}},
       {"scene", {{"lights", {{{"type", "directional"}, {"elevation", 30}, {"azimuth", 45}}}}}}});
  job.plan = plan_bake(job.spec, SurfaceFacts{0.25});
  ASSERT_TRUE(job.plan.surface);
  {
    const auto owned = open();
    owned->insert_or_get(job);
  }
  const auto back = open()->get("typed");
  ASSERT_TRUE(back);
  EXPECT_EQ(back->spec.to_json(), job.spec.to_json());
  EXPECT_EQ(plan_to_json(back->plan), plan_to_json(job.plan));
  ASSERT_TRUE(back->plan.surface);
  EXPECT_EQ(back->plan.surface->max_slope, 0.25);
  EXPECT_TRUE(back->spec_error.empty());
}

// A store from before notify URLs (SQLite schema 7, PostgreSQL 3), as that release left it: the
// table without the `notify` column.
void age_to_before_notify(StoreBackend& backend, int version) {
  backend.sql("ALTER TABLE jobs DROP COLUMN notify");
  backend.set_schema_version(version);
}

// A store from before warnings (SQLite schema 6, PostgreSQL 2): without `warnings` either.
void age_to_before_warnings(StoreBackend& backend, int version) {
  backend.sql("ALTER TABLE jobs DROP COLUMN notify");
  backend.sql("ALTER TABLE jobs DROP COLUMN warnings");
  backend.set_schema_version(version);
}

// A store the release before typed plans wrote (SQLite schema 5, PostgreSQL 1) held the
// explained plan in the plan column. Opened by this one, its jobs keep everything else and run
// the plan of their spec, planned without the map's facts (the worker refines it by the
// heights).
TEST_P(JobStoreContract, MigratesTheExplainedPlanOfThePreviousRelease) {
  JobRecord job = make_job("old");
  job.spec = parse_spec({{"outputs", {"normal", "ao"}}, {"priority", 65}});
  { open()->insert_or_get(job); }
  const json explained = {
      {"effects", json::array()}, {"stages", json::array()}, {"seconds", 1.5}, {"bytes", 1024}};
  backend().sql("UPDATE jobs SET plan = '" + explained.dump() + "'");
  age_to_before_warnings(backend(), backend().current_version() - 3);
  const auto owned = open();
  EXPECT_EQ(backend().schema_version(), backend().current_version());
  const auto old = owned->get("old");
  ASSERT_TRUE(old);
  EXPECT_EQ(old->spec.to_json(), job.spec.to_json());
  EXPECT_EQ(plan_to_json(old->plan), plan_to_json(plan_bake(job.spec)));
  EXPECT_FALSE(old->plan.surface);
  EXPECT_EQ(old->input["filename"], "old.png");
  const auto claimed = owned->claim_next("w", "pocl:0", "cpu");
  ASSERT_TRUE(claimed);
  EXPECT_EQ(claimed->id, "old");
  EXPECT_TRUE(claimed->plan.accumulates(Accumulator::ao));
}

// A job keeps the warnings and the notify URL its submission gave it, through insert, restore
// and reopening.
TEST_P(JobStoreContract, KeepsTheWarningsAndTheNotifyUrl) {
  JobRecord job = make_job("warned");
  job.warnings =
      json::array({"every height is 0: the surface is flat", "no live worker has a gpu"});
  job.notify = "https://pipeline.studio:8443/hbake?farm=a";
  JobRecord restored = make_job("restored");
  restored.state = JobState::succeeded;
  restored.warnings = json::array({"the image is 1 x 1 texels"});
  restored.notify = "http://127.0.0.1:9/done";
  {
    const auto store = open();
    EXPECT_EQ(store->insert_or_get(job).warnings, job.warnings);
    store->restore(restored);
    store->insert_or_get(make_job("plain"));
  }
  const auto store = open();
  EXPECT_EQ(store->get("warned")->warnings, job.warnings);
  EXPECT_EQ(store->get("restored")->warnings, restored.warnings);
  EXPECT_EQ(store->get("plain")->warnings, json::array());
  EXPECT_EQ(store->get("warned")->notify, job.notify);
  EXPECT_EQ(store->get("restored")->notify, restored.notify);
  EXPECT_EQ(store->get("plain")->notify, "");
  for (const JobRecord& listed : store->list(std::nullopt, 10, 0, std::nullopt)) {
    EXPECT_EQ(listed.warnings, store->get(listed.id)->warnings) << listed.id;
    EXPECT_EQ(listed.notify, store->get(listed.id)->notify) << listed.id;
  }
}

// A store the previous release wrote (no warnings column) migrates: its jobs read with no
// warnings and run; new jobs keep theirs.
TEST_P(JobStoreContract, MigratesAStoreFromBeforeWarnings) {
  { open()->insert_or_get(make_job("old")); }
  age_to_before_warnings(backend(), backend().current_version() - 2);
  const auto owned = open();
  EXPECT_EQ(backend().schema_version(), backend().current_version());
  const auto old = owned->get("old");
  ASSERT_TRUE(old);
  EXPECT_EQ(old->warnings, json::array());
  EXPECT_EQ(old->input["filename"], "old.png");
  JobRecord warned = make_job("new");
  warned.warnings = json::array({"the image is 2 x 2 texels"});
  owned->insert_or_get(warned);
  EXPECT_EQ(open()->get("new")->warnings, warned.warnings);
  EXPECT_EQ(owned->claim_next("w", "pocl:0", "cpu")->id, "old");
}

// A store the previous release wrote (no notify column) migrates: its jobs name no URL and run;
// new jobs keep theirs.
TEST_P(JobStoreContract, MigratesAStoreFromBeforeNotifyUrls) {
  JobRecord old = make_job("old");
  old.warnings = json::array({"the image is 3 x 3 texels"});
  { open()->insert_or_get(old); }
  age_to_before_notify(backend(), backend().current_version() - 1);
  const auto owned = open();
  EXPECT_EQ(backend().schema_version(), backend().current_version());
  EXPECT_EQ(owned->get("old")->notify, "");
  EXPECT_EQ(owned->get("old")->warnings, old.warnings);
  JobRecord told = make_job("new");
  told.notify = "http://hooks.studio/hbake";
  owned->insert_or_get(told);
  EXPECT_EQ(open()->get("new")->notify, told.notify);
  EXPECT_EQ(owned->claim_next("w", "pocl:0", "cpu")->id, "old");
}

// A stored spec this release no longer accepts is kept as it was, shown, and refused with why
// when the job would bake; the rest of the store reads on.
TEST_P(JobStoreContract, KeepsASpecThatNoLongerParses) {
  { open()->insert_or_get(make_job("odd")); }
  const json stored = {{"outputs", {"normal"}}, {"horizon", {{"directions", 100000}}}};
  backend().sql("UPDATE jobs SET spec = '" + stored.dump() + "' WHERE id = 'odd'");
  const auto owned = open();
  owned->insert_or_get(make_job("fine"));
  const auto odd = owned->get("odd");
  ASSERT_TRUE(odd);
  EXPECT_EQ(spec_json(*odd), stored);
  EXPECT_NE(odd->spec_error.find("directions"), std::string::npos) << odd->spec_error;
  try {
    readable_spec(*odd);
    FAIL() << "an unreadable spec was baked";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::invalid_spec);
    EXPECT_NE(std::string(e.what()).find("job odd"), std::string::npos) << e.what();
  }
  EXPECT_EQ(owned->list(std::nullopt, 10, 0, std::nullopt).size(), 2u);
}

TEST_P(JobStoreContract, RefusesASchemaFromANewerRelease) {
  { open()->insert_or_get(make_job("j")); }
  backend().set_schema_version(99);
  try {
    open();
    FAIL() << "opened a schema from the future";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::io);
    EXPECT_NE(std::string(e.what()).find("schema version 99"), std::string::npos) << e.what();
  }
  EXPECT_EQ(backend().schema_version(), 99);  // left as it was
}

// A job that did not succeed lists no outputs, whatever its worker passed (issue 10: failed jobs
// listed partial outputs whose download then answered 409).
TEST_P(JobStoreContract, OnlyASucceededJobKeepsOutputs) {
  const auto owned = open();
  JobStore& store = *owned;
  const json outputs = json::array({{{"map", "normal"}, {"file", "normal.exr"}}});
  for (const auto state : {JobState::failed, JobState::canceled, JobState::succeeded}) {
    const std::string id = std::string("j-") + state_name(state);
    store.insert_or_get(make_job(id));
    const auto claimed = store.claim_next("w", "pocl:0", "cpu");
    ASSERT_TRUE(claimed && claimed->id == id);
    ASSERT_TRUE(store.finish(id, claimed->attempts, state, json::array(), outputs, nullptr));
    EXPECT_EQ(store.get(id)->outputs, state == JobState::succeeded ? outputs : json::array())
        << state_name(state);
  }
}

TEST_P(JobStoreContract, RemoveDeletesOnlyFinishedJobs) {
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("queued"));
  store.insert_or_get(make_job("running"));
  store.insert_or_get(make_job("done"));
  ASSERT_EQ(store.cancel_queued("done")->state, JobState::canceled);
  ASSERT_EQ(store.claim_next("w", "pocl:0", "cpu")->id, "queued");
  EXPECT_FALSE(store.remove("queued"));   // running now
  EXPECT_FALSE(store.remove("running"));  // still queued
  EXPECT_FALSE(store.remove("nobody"));
  EXPECT_TRUE(store.remove("done"));
  EXPECT_FALSE(store.get("done"));
  EXPECT_FALSE(store.remove("done"));
  EXPECT_TRUE(store.get("queued"));
  EXPECT_TRUE(store.get("running"));
}

TEST_P(JobStoreContract, ListFinishedBeforeIsOldestFirstAndSkipsUnfinished) {
  const auto owned = open();
  JobStore& store = *owned;
  for (const char* id : {"a", "b", "c", "q"}) store.insert_or_get(make_job(id));
  for (const char* id : {"b", "a", "c"}) {
    ASSERT_EQ(store.cancel_queued(id)->state, JobState::canceled);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));  // distinct finished_at
  }
  const std::string cutoff = utc_time(std::chrono::system_clock::now() + std::chrono::seconds(1));
  EXPECT_EQ(store.list_finished_before(cutoff, 10), (std::vector<std::string>{"b", "a", "c"}));
  EXPECT_EQ(store.list_finished_before(cutoff, 2), (std::vector<std::string>{"b", "a"}));
  EXPECT_TRUE(store.list_finished_before("2000-01-01T00:00:00.000Z", 10).empty());
  EXPECT_EQ(store.get("q")->state, JobState::queued);
}

TEST_P(JobStoreContract, RestoreKeepsTheRecordAsGiven) {
  const auto owned = open();
  JobStore& store = *owned;
  JobRecord done = make_job("done", 70, "cpu", "key-1");
  done.state = JobState::succeeded;
  done.created_at = "2026-01-01T00:00:00.000Z";
  done.finished_at = "2026-01-01T00:01:00.000Z";
  done.progress = 1.0;
  done.stage = "done";
  done.device = "pocl:0";
  done.attempts = 1;
  done.outputs = json::array({{{"map", "normal"}, {"file", "normal.exr"}}});
  done.stages = json::array({{{"name", "decode"}, {"seconds", 0.1}}});
  store.restore(done);
  store.restore(make_job("later"));
  const auto got = store.get("done");
  ASSERT_TRUE(got);
  EXPECT_EQ(got->state, JobState::succeeded);
  EXPECT_EQ(got->priority, 70);
  EXPECT_EQ(got->device_constraint, "cpu");
  EXPECT_EQ(got->created_at, done.created_at);
  EXPECT_EQ(got->finished_at, done.finished_at);
  EXPECT_EQ(got->outputs, done.outputs);
  EXPECT_EQ(got->stages, done.stages);
  EXPECT_EQ(got->stage, "done");
  EXPECT_EQ(got->device, "pocl:0");
  EXPECT_EQ(got->request_hash, "hash-of-done");
  EXPECT_EQ(store.find_by_idempotency_key("key-1", "")->id, "done");
  EXPECT_LT(got->seq, store.get("later")->seq);
  EXPECT_EQ(store.claim_next("w", "pocl:0", "cpu")->id, "later");  // the restored queued one
}

// Every change the store makes to a record raises its revision (the API's ETag), and the
// revision agrees with the record read after it; a record removed and restored under the same id
// is told apart by its seq.
TEST_P(JobStoreContract, EveryChangeRaisesTheRevision) {
  const auto owned = open();
  JobStore& store = *owned;
  EXPECT_FALSE(store.revision("nope"));
  JobRecord in = make_job("a");
  in.tenant = "studio";
  store.insert_or_get(in);
  store.insert_or_get(make_job("b"));
  std::vector<std::int64_t> seen;
  auto step = [&](const char* what) {
    const auto r = store.revision("a");
    ASSERT_TRUE(r) << what;
    const auto got = store.get("a");
    EXPECT_EQ(r->rev, got->revision) << what;
    EXPECT_EQ(r->seq, got->seq) << what;
    EXPECT_EQ(r->tenant, "studio") << what;
    if (!seen.empty()) {
      EXPECT_GT(r->rev, seen.back()) << what;
    }
    seen.push_back(r->rev);
  };
  step("inserted");
  const int attempt = store.claim_next("w", "pocl:0", "cpu")->attempts;
  step("claimed");
  ASSERT_TRUE(store.update_progress("a", attempt, 0.5, "integrate", 3.0));
  step("progress");
  ASSERT_TRUE(store.requeue("a", attempt));
  step("requeued");
  ASSERT_TRUE(store.claim_next("w", "pocl:0", "cpu"));
  step("claimed again");
  EXPECT_EQ(store.requeue_lost(std::chrono::milliseconds(0), 3).size(), 1u);
  step("requeued at startup");
  store.cancel_queued("a");
  step("canceled");
  const auto before = store.revision("b")->rev;
  ASSERT_FALSE(store.update_progress("b", 7, 0.5, "x", 1.0));  // refused: no change, no raise
  EXPECT_EQ(store.revision("b")->rev, before);
  const int b_attempt = store.claim_next("w", "pocl:0", "cpu")->attempts;
  ASSERT_TRUE(
      store.finish("b", b_attempt, JobState::succeeded, json::array(), json::array(), nullptr));
  EXPECT_GT(store.revision("b")->rev, before);

  const auto old = *store.revision("a");
  const JobRecord a = *store.get("a");
  ASSERT_TRUE(store.remove("a"));
  EXPECT_FALSE(store.revision("a"));
  store.restore(a);
  EXPECT_NE(job_etag(store.revision("a")->seq, store.revision("a")->rev),
            job_etag(old.seq, old.rev));
}

TEST_P(JobStoreContract, HealthReportsAFailingStore) {
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("j"));
  EXPECT_EQ(store.health(), "");
  backend().sql("DROP TABLE jobs");
  const std::string problem = store.health();
  // SQLite: "no such table: jobs"; PostgreSQL: 'relation "jobs" does not exist'.
  EXPECT_NE(problem.find("jobs"), std::string::npos) << problem;
  EXPECT_NE(problem.find("job store:"), std::string::npos) << problem;
  EXPECT_THROW(store.get("j"), Error);
}

// Two connections claiming from one queue at once (two daemons on one database): every job is
// claimed exactly once, each claim under attempt 1.
TEST_P(JobStoreContract, ConcurrentClaimsNeverTakeAJobTwice) {
  constexpr int kJobs = 60;
  {
    const auto store = open();
    for (int i = 0; i < kJobs; ++i) store->insert_or_get(make_job("j" + std::to_string(i)));
  }
  std::vector<std::vector<std::string>> claimed(3);
  std::atomic<int> failures{0};
  std::vector<std::thread> workers;
  for (int w = 0; w < 3; ++w)
    workers.emplace_back([&, w, store = std::shared_ptr<JobStore>(open())] {
      try {
        while (auto job = store->claim_next("w" + std::to_string(w), "pocl:0", "cpu")) {
          if (job->attempts != 1) ++failures;
          claimed[static_cast<std::size_t>(w)].push_back(job->id);
          if (!store->finish(job->id, job->attempts, JobState::succeeded, json::array(),
                             json::array(), nullptr))
            ++failures;
        }
      } catch (const Error& e) {
        ADD_FAILURE() << e.what();
      }
    });
  for (auto& t : workers) t.join();
  std::multiset<std::string> all;
  for (const auto& ids : claimed) all.insert(ids.begin(), ids.end());
  EXPECT_EQ(all.size(), static_cast<std::size_t>(kJobs));
  EXPECT_EQ(std::set<std::string>(all.begin(), all.end()).size(), static_cast<std::size_t>(kJobs));
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(open()->count(JobState::succeeded, std::nullopt), kJobs);
}

// A worker's claims hold while its heartbeat is fresh; once it is older than the lease its
// running jobs go back to the queue (each lost attempt listed), and its late writes are refused.
TEST_P(JobStoreContract, ASilentWorkerLosesItsJobsAfterTheLease) {
  using std::chrono::milliseconds;
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("a"));
  store.insert_or_get(make_job("b"));
  store.heartbeat("host/1", {{"devices", json::array({"pocl:0"})}});
  store.heartbeat("host/2", json::object());
  ASSERT_EQ(store.claim_next("host/1/pocl:0", "pocl:0", "cpu")->id, "a");
  ASSERT_EQ(store.claim_next("host/2/pocl:0", "pocl:0", "cpu")->id, "b");
  EXPECT_TRUE(store.requeue_lost(milliseconds(60000), 3).empty());  // both fresh
  const auto workers = store.workers(milliseconds(60000));
  ASSERT_EQ(workers.size(), 2u);
  EXPECT_EQ(workers[0].id, "host/1");
  EXPECT_EQ(workers[0].info["devices"][0], "pocl:0");
  EXPECT_GE(workers[0].heartbeat_age, 0.0);
  EXPECT_LT(workers[0].heartbeat_age, 30.0);
  EXPECT_FALSE(workers[0].started_at.empty());

  std::this_thread::sleep_for(milliseconds(300));
  store.heartbeat("host/2", json::object());  // host/1 goes silent
  const auto lost = store.requeue_lost(milliseconds(200), 3);
  ASSERT_EQ(lost.size(), 1u);
  EXPECT_EQ(lost[0].id, "a");
  EXPECT_EQ(lost[0].attempt, 1);
  EXPECT_EQ(lost[0].worker, "host/1");
  EXPECT_EQ(lost[0].state, JobState::queued);
  EXPECT_EQ(store.workers(milliseconds(200)).size(), 1u);  // only host/2 is fresh
  const JobRecord a = *store.get("a");
  EXPECT_EQ(a.state, JobState::queued);
  EXPECT_EQ(a.owner, "");
  EXPECT_EQ(store.get("b")->state, JobState::running);
  // host/1 comes back (SIGCONT): its attempt is gone.
  store.heartbeat("host/1", json::object());
  EXPECT_FALSE(store.update_progress("a", 1, 0.9, "late", 1.0));
  EXPECT_FALSE(store.finish("a", 1, JobState::succeeded, json::array(), json::array(), nullptr));
  const auto again = store.claim_next("host/2/pocl:0", "pocl:0", "cpu");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->id, "a");
  EXPECT_EQ(again->attempts, 2);
  EXPECT_FALSE(store.finish("a", 1, JobState::succeeded, json::array(), json::array(), nullptr));
  EXPECT_TRUE(store.finish("a", 2, JobState::succeeded, json::array(), json::array(), nullptr));
  // A clean shutdown retires the worker: its jobs are lost at once, whatever the lease.
  store.retire_worker("host/2");
  const auto retired = store.requeue_lost(milliseconds(60000), 3);
  ASSERT_EQ(retired.size(), 1u);
  EXPECT_EQ(retired[0].id, "b");
  EXPECT_TRUE(store.workers(milliseconds(60000)).size() == 1u);
}

// Workers that died without retiring are forgotten after a silence; the fresh ones stay, and a
// forgotten worker's running job is still lost to the reaper as before.
TEST_P(JobStoreContract, LongSilentWorkersAreForgottenAndTheirJobsStillReaped) {
  using std::chrono::milliseconds;
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("a"));
  store.heartbeat("host/dead", json::object());
  ASSERT_EQ(store.claim_next("host/dead/pocl:0", "pocl:0", "cpu")->id, "a");
  std::this_thread::sleep_for(milliseconds(300));
  store.heartbeat("host/alive", json::object());
  EXPECT_EQ(store.forget_workers(milliseconds(60000)), 0);  // nobody silent that long
  EXPECT_EQ(store.forget_workers(milliseconds(200)), 1);
  EXPECT_EQ(store.forget_workers(milliseconds(200)), 0);
  const auto left = store.workers(milliseconds(60000));
  ASSERT_EQ(left.size(), 1u);
  EXPECT_EQ(left[0].id, "host/alive");
  const auto lost = store.requeue_lost(milliseconds(60000), 3);
  ASSERT_EQ(lost.size(), 1u);
  EXPECT_EQ(lost[0].id, "a");
  EXPECT_EQ(lost[0].worker, "host/dead");
  // It comes back: registered anew.
  store.heartbeat("host/dead", json::object());
  EXPECT_EQ(store.workers(milliseconds(60000)).size(), 2u);
}

// A job whose every attempt loses its worker (it kills its daemon, say) stops after
// max_attempts, failed with each lost attempt named.
TEST_P(JobStoreContract, AJobThatKeepsLosingItsWorkerFailsAfterMaxAttempts) {
  const auto owned = open();
  JobStore& store = *owned;
  store.insert_or_get(make_job("doomed"));
  // A drain that put it back (attempt 1) is not a lost attempt.
  ASSERT_TRUE(store.claim_next("host/0/pocl:0", "pocl:0", "cpu"));
  ASSERT_TRUE(store.requeue("doomed", 1));
  for (int attempt = 2; attempt <= 4; ++attempt) {
    const auto job =
        store.claim_next("host/" + std::to_string(attempt - 1) + "/pocl:0", "pocl:0", "cpu");
    ASSERT_TRUE(job);
    ASSERT_EQ(job->attempts, attempt);
    const auto lost = store.requeue_lost(std::chrono::milliseconds(0), 3);
    ASSERT_EQ(lost.size(), 1u);
    EXPECT_EQ(lost[0].state, attempt < 4 ? JobState::queued : JobState::failed);
  }
  EXPECT_FALSE(store.claim_next("w", "pocl:0", "cpu"));
  const JobRecord j = *store.get("doomed");
  EXPECT_EQ(j.state, JobState::failed);
  EXPECT_FALSE(j.finished_at.empty());
  EXPECT_EQ(j.error["code"], "worker_lost");
  ASSERT_EQ(j.error["attempts"].size(), 3u);
  EXPECT_EQ(j.error["attempts"][2]["worker"], "host/3");
  const std::string message = j.error["message"];
  EXPECT_NE(message.find("lost its worker 3 times"), std::string::npos) << message;
  EXPECT_NE(message.find("attempt 2 on host/1"), std::string::npos) << message;
  EXPECT_TRUE(store.requeue_lost(std::chrono::milliseconds(0), 3).empty());
}

// Two daemons reaping at the same moment change each lost job once.
TEST_P(JobStoreContract, ConcurrentReapersRequeueEachJobOnce) {
  constexpr int kJobs = 30;
  {
    const auto store = open();
    for (int i = 0; i < kJobs; ++i) {
      store->insert_or_get(make_job("j" + std::to_string(i)));
      ASSERT_TRUE(store->claim_next("dead/1/pocl:0", "pocl:0", "cpu"));
    }
  }
  std::atomic<int> requeued{0};
  std::vector<std::thread> reapers;
  for (int r = 0; r < 3; ++r)
    reapers.emplace_back([&, store = std::shared_ptr<JobStore>(open())] {
      try {
        requeued += static_cast<int>(store->requeue_lost(std::chrono::milliseconds(0), 3).size());
      } catch (const Error& e) {
        ADD_FAILURE() << e.what();
      }
    });
  for (auto& t : reapers) t.join();
  const auto store = open();
  // A reaper skips rows another holds, and a later one finds them already queued.
  EXPECT_EQ(requeued.load(), kJobs);
  EXPECT_EQ(store->count(JobState::queued, std::nullopt), kJobs);
  for (int i = 0; i < kJobs; ++i) EXPECT_EQ(store->get("j" + std::to_string(i))->error, nullptr);
}

}  // namespace
}  // namespace hbake::store
