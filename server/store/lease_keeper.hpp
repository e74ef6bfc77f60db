// This daemon's lease on the jobs it runs (job_store.hpp, "Leases"): it registers the daemon as
// a worker, heartbeats on its own thread, and on each beat re-queues the jobs of workers that
// went silent (any daemon of a farm may reap; the store fences each change). Its destructor
// stops the thread and retires the worker, so a clean shutdown frees its jobs at once.
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "store/job_store.hpp"

namespace hbake::store {

struct LeaseOptions {
  std::chrono::milliseconds heartbeat{2000};  // how often this daemon says it is alive
  std::chrono::milliseconds lease{10000};     // silence after which a worker loses its jobs
  int max_attempts = 3;                       // claims a job gets before it fails
  std::chrono::milliseconds forget{3600000};  // silence after which a worker's row is removed
};

class LeaseKeeper {
 public:
  // Heartbeats once before it returns (throws the store's Error: a daemon that cannot register
  // must not claim jobs), then every `options.heartbeat`. `info` is called for each beat;
  // `on_lost` for each job a beat took from a lost worker.
  LeaseKeeper(JobStore& store, std::string worker, std::function<nlohmann::json()> info,
              LeaseOptions options, std::function<void(const LostJob&)> on_lost);
  ~LeaseKeeper();
  LeaseKeeper(const LeaseKeeper&) = delete;
  LeaseKeeper& operator=(const LeaseKeeper&) = delete;

  const std::string& worker() const { return worker_; }

 private:
  void beat();

  JobStore& store_;
  std::string worker_;
  std::function<nlohmann::json()> info_;
  LeaseOptions options_;
  std::function<void(const LostJob&)> on_lost_;
  // Since when this worker's heartbeats land (an unset value: the last one failed). After the
  // store was away it reaps nobody until it has been back a whole lease: every live worker's
  // heartbeat went stale together, and the first daemon back must not take the others' jobs.
  std::optional<std::chrono::steady_clock::time_point> beating_since_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace hbake::store
