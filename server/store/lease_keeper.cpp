#include "store/lease_keeper.hpp"

#include <algorithm>
#include <cstdio>

namespace hbake::store {

LeaseKeeper::LeaseKeeper(JobStore& store, std::string worker, std::function<nlohmann::json()> info,
                         LeaseOptions options, std::function<void(const LostJob&)> on_lost)
    : store_(store),
      worker_(std::move(worker)),
      info_(std::move(info)),
      options_(options),
      on_lost_(std::move(on_lost)) {
  store_.heartbeat(worker_, info_());
  // At start, jobs whose workers fell silent before it are taken at once.
  beating_since_ = std::chrono::steady_clock::now() - options_.lease;
  thread_ = std::thread([this] {
    std::unique_lock lock(mutex_);
    while (!wake_.wait_for(lock, options_.heartbeat, [this] { return stopping_; })) {
      lock.unlock();
      beat();
      lock.lock();
    }
  });
}

LeaseKeeper::~LeaseKeeper() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  thread_.join();
  try {
    store_.retire_worker(worker_);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hbaked: cannot retire worker %s: %s\n", worker_.c_str(), e.what());
  }
}

void LeaseKeeper::beat() {
  // A store that fails now and then costs a beat, not the daemon: the lease is long enough for
  // several to fail before this worker's jobs are taken.
  try {
    store_.heartbeat(worker_, info_());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hbaked: heartbeat of %s failed: %s\n", worker_.c_str(), e.what());
    beating_since_.reset();
    return;
  }
  const auto now = std::chrono::steady_clock::now();
  if (!beating_since_) beating_since_ = now;
  if (now - *beating_since_ < options_.lease) return;  // back from an outage: others beat first
  try {
    for (const auto& lost : store_.requeue_lost(options_.lease, options_.max_attempts)) {
      std::fprintf(stderr, "hbaked: job %s attempt %d lost its worker %s: %s\n", lost.id.c_str(),
                   lost.attempt, lost.worker.c_str(),
                   lost.state == JobState::failed ? "failed (attempts used up)" : "re-queued");
      on_lost_(lost);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hbaked: re-queueing lost jobs failed: %s\n", e.what());
  }
  try {
    // Daemons that died without retiring leave a row each; after an hour's silence it goes (the
    // lease took their jobs long before).
    (void)store_.forget_workers(std::max(options_.forget, 2 * options_.lease));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hbaked: forgetting silent workers failed: %s\n", e.what());
  }
}

}  // namespace hbake::store
