// The v1 HTTP API (docs/api.md) on a cpp-httplib server: routes, request limits and the JSON
// error mapping. Every handler converts exceptions exactly once, into {"error": {...}}.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "service/auth.hpp"
#include "service/event_hub.hpp"
#include "service/store_names.hpp"
#include "service/metrics.hpp"
#include "service/scheduler.hpp"
#include "service/service.hpp"

namespace httplib {
class Server;
}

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

struct ApiContext {
  ApiContext(const ServeOptions& o, JobStore& s, EventHub& h, Scheduler& sc, Metrics& m,
             std::atomic<bool>& d, TokenStore* t)
      : options(o),
        store(s),
        hub(h),
        scheduler(sc),
        metrics(m),
        draining(d),
        tokens(t),
        limiter(o.tenant_submissions_per_minute, o.tenant_max_queued) {}
  const ServeOptions& options;
  JobStore& store;
  EventHub& hub;
  Scheduler& scheduler;
  Metrics& metrics;
  std::atomic<bool>& draining;
  TokenStore* tokens;  // null: --auth none (every caller is the anonymous admin)
  TenantLimiter limiter;
  std::atomic<int> streams{0};
  std::atomic<std::int64_t> upload_bytes{0};  // request bodies of POST /v1/jobs being received
  std::atomic<int> renders{0};  // render.png and height.png being made (CPU-bound, bounded)
  JobBodyCache job_bodies;
};

// Method, path template (as docs/openapi.json lists them) and the scope every route needs;
// nullopt: open to anyone (health checks).
struct Route {
  const char* method;
  const char* path;
  std::optional<Scope> scope;
};
const std::vector<Route>& api_routes();
// The route a request's method and path name, or null.
const Route* match_route(const std::string& method, const std::string& path);
// The methods the API takes on `path` ("GET, HEAD, POST"), empty for a path it does not have.
std::string allowed_methods(const std::string& path);

void mount_api(httplib::Server& server, ApiContext& ctx);

// The committed OpenAPI document (docs/openapi.json), embedded at build time.
const char* openapi_document();

}  // namespace hbake::service
