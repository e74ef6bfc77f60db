// The event hub on its own: a finished job's events stay for late subscribers, then go, so the
// hub's size is bounded however many jobs have run (issue 10: RSS grew ~0.9 KB per finished job).
#include <gtest/gtest.h>

#include <string>
#include <thread>

#include "service/event_hub.hpp"

namespace hbake::service {
namespace {

using namespace std::chrono_literals;

void run_to_end(EventHub& hub, const std::string& id) {
  hub.publish(id, JobState::queued, 0.0, "", -1);
  hub.publish(id, JobState::running, 0.0, "", -1);
  hub.publish(id, JobState::running, 0.5, "horizon", 1.0);
  hub.publish(id, JobState::succeeded, 1.0, "", -1);
}

TEST(EventHub, SizeStaysBoundedAfterManyFinishedJobs) {
  EventHub hub(30s, 16);
  hub.publish("still-running", JobState::running, 0.1, "normals", -1);
  for (int i = 0; i < 10000; ++i) run_to_end(hub, "job-" + std::to_string(i));
  EXPECT_LE(hub.size(), 17u);
  EXPECT_GT(hub.latest("still-running"), 0u);  // only finished jobs are forgotten
  EXPECT_GT(hub.latest("job-9999"), 0u);       // the newest finished ones are still there
  EXPECT_EQ(hub.latest("job-0"), 0u);
}

TEST(EventHub, FinishedJobIsForgottenAfterItsRetention) {
  EventHub hub(50ms, 1000);
  run_to_end(hub, "a");
  // A subscriber between two waits when the job ended still gets the final event.
  const auto late = hub.wait("a", 0, 0ms);
  ASSERT_FALSE(late.empty());
  EXPECT_EQ(late.back().state, JobState::succeeded);
  std::this_thread::sleep_for(100ms);
  run_to_end(hub, "b");  // any publish forgets what has expired
  EXPECT_EQ(hub.latest("a"), 0u);
  EXPECT_GT(hub.latest("b"), 0u);
  EXPECT_EQ(hub.size(), 1u);
}

}  // namespace
}  // namespace hbake::service
