// The bodies GET /v1/jobs/{id} answers with, kept by job and ETag (api_jobs.cpp).
#pragma once

#include <cstddef>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <utility>

namespace hbake::service {

// Serialised bodies of GET /v1/jobs/{id} by job and ETag, so a poll of a job that has not changed
// costs one small store query and no JSON work. Bounded; safe from every handler thread.
class JobBodyCache {
 public:
  using Body = std::shared_ptr<const std::string>;
  Body find(const std::string& id, const std::string& etag);
  void put(const std::string& id, const std::string& etag, Body body);
  void erase(const std::string& id);

  static constexpr std::size_t kCapacity = 1024;

 private:
  std::mutex mutex_;
  std::unordered_map<std::string, std::pair<std::string, Body>> bodies_;  // id -> (etag, body)
};

}  // namespace hbake::service
