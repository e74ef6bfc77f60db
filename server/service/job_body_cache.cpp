#include "service/job_body_cache.hpp"

namespace hbake::service {

JobBodyCache::Body JobBodyCache::find(const std::string& id, const std::string& etag) {
  std::lock_guard lock(mutex_);
  const auto it = bodies_.find(id);
  return it != bodies_.end() && it->second.first == etag ? it->second.second : nullptr;
}

void JobBodyCache::put(const std::string& id, const std::string& etag, Body body) {
  std::lock_guard lock(mutex_);
  if (bodies_.size() >= kCapacity && !bodies_.count(id)) bodies_.erase(bodies_.begin());
  bodies_[id] = {etag, std::move(body)};
}

void JobBodyCache::erase(const std::string& id) {
  std::lock_guard lock(mutex_);
  bodies_.erase(id);
}

}  // namespace hbake::service
