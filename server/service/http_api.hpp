// The v1 HTTP API (docs/api.md) on a cpp-httplib server: routes, request limits and the JSON
// error mapping. Every handler converts exceptions exactly once, into {"error": {...}}.
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include "service/event_hub.hpp"
#include "service/job_store.hpp"
#include "service/metrics.hpp"
#include "service/scheduler.hpp"
#include "service/service.hpp"

namespace httplib {
class Server;
}

namespace hbake::service {

struct ApiContext {
  ApiContext(const ServeOptions& o, JobStore& s, EventHub& h, Scheduler& sc, Metrics& m,
             std::atomic<bool>& d)
      : options(o), store(s), hub(h), scheduler(sc), metrics(m), draining(d) {}
  const ServeOptions& options;
  JobStore& store;
  EventHub& hub;
  Scheduler& scheduler;
  Metrics& metrics;
  std::atomic<bool>& draining;
  std::atomic<int> streams{0};
};

// Method and path template of every route, as docs/openapi.json lists them.
struct Route {
  const char* method;
  const char* path;
};
const std::vector<Route>& api_routes();

void mount_api(httplib::Server& server, ApiContext& ctx);

// The committed OpenAPI document (docs/openapi.json), embedded at build time.
const char* openapi_document();

}  // namespace hbake::service
