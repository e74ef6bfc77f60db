// Live job updates for SSE subscribers: the latest state and progress per job, a version number
// that grows with every change, and a wait with timeout (so a stream can send keepalives and
// notice shutdown). Subscribers see every state change in order; progress may be coalesced.
//
// A finished job's events are kept only for a while (`retention`, and at most `max_finished`
// finished jobs), for subscribers that are between two waits when the job ends; then the hub
// forgets the job, so its memory stays bounded however many jobs the daemon has run. A stream
// that subscribes later reads the final state from the store, as every stream does first.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>

#include "service/store_names.hpp"

namespace hbake::service {

struct JobEvent {
  std::uint64_t version = 0;
  bool state_change = false;  // the first event in this state
  JobState state = JobState::queued;
  double fraction = 0.0;
  std::string stage;
  double eta_seconds = -1.0;
};

class EventHub {
 public:
  explicit EventHub(std::chrono::milliseconds retention = std::chrono::seconds(30),
                    std::size_t max_finished = 1024)
      : retention_(retention), max_finished_(max_finished) {}

  void publish(const std::string& id, JobState state, double fraction, const std::string& stage,
               double eta_seconds);
  // Events of job `id` newer than `seen`, waiting up to `timeout` for one; state changes are all
  // kept, consecutive progress events collapse into the newest. Empty on timeout or shutdown.
  std::deque<JobEvent> wait(const std::string& id, std::uint64_t seen,
                            std::chrono::milliseconds timeout);
  // The newest event's version for job `id` (0: none yet). A subscriber reads this before it
  // reads the job's current state, then waits for anything newer.
  std::uint64_t latest(const std::string& id) const;
  void shutdown();
  bool stopping() const;
  // How many jobs the hub holds events for.
  std::size_t size() const;

 private:
  using Clock = std::chrono::steady_clock;
  void forget_expired(Clock::time_point now);  // under mutex_

  const std::chrono::milliseconds retention_;
  const std::size_t max_finished_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::map<std::string, std::deque<JobEvent>> events_;  // per job, bounded (see publish)
  std::deque<std::pair<Clock::time_point, std::string>> finished_;  // oldest first
  std::uint64_t version_ = 0;
  bool stopping_ = false;
};

}  // namespace hbake::service
