#include "service/event_hub.hpp"

namespace hbake::service {

void EventHub::publish(const std::string& id, JobState state, double fraction,
                       const std::string& stage, double eta_seconds) {
  {
    std::lock_guard lock(mutex_);
    auto& q = events_[id];
    const bool change = q.empty() || q.back().state != state;
    const JobEvent e{++version_, change, state, fraction, stage, eta_seconds};
    // Progress replaces the previous progress in the same state; state changes are all kept.
    if (!change && !q.back().state_change)
      q.back() = e;
    else
      q.push_back(e);
    while (q.size() > 64) q.pop_front();
    const auto now = Clock::now();
    if (is_final(state) && change) finished_.emplace_back(now, id);
    forget_expired(now);
  }
  changed_.notify_all();
}

void EventHub::forget_expired(Clock::time_point now) {
  while (!finished_.empty() &&
         (finished_.size() > max_finished_ || now - finished_.front().first >= retention_)) {
    // Only if it is still final: nothing publishes for a job after its end, but be safe.
    if (auto it = events_.find(finished_.front().second);
        it != events_.end() && !it->second.empty() && is_final(it->second.back().state))
      events_.erase(it);
    finished_.pop_front();
  }
}

std::size_t EventHub::size() const {
  std::lock_guard lock(mutex_);
  return events_.size();
}

std::deque<JobEvent> EventHub::wait(const std::string& id, std::uint64_t seen,
                                    std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  auto newer = [&] {
    std::deque<JobEvent> out;
    auto it = events_.find(id);
    if (it == events_.end()) return out;
    for (const auto& e : it->second)
      if (e.version > seen) out.push_back(e);
    return out;
  };
  std::deque<JobEvent> out;
  changed_.wait_for(lock, timeout, [&] {
    out = newer();
    return stopping_ || !out.empty();
  });
  return out;
}

std::uint64_t EventHub::latest(const std::string& id) const {
  std::lock_guard lock(mutex_);
  auto it = events_.find(id);
  return it == events_.end() || it->second.empty() ? 0 : it->second.back().version;
}

void EventHub::shutdown() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  changed_.notify_all();
}

bool EventHub::stopping() const {
  std::lock_guard lock(mutex_);
  return stopping_;
}

}  // namespace hbake::service
