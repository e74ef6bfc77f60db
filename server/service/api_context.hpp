// What every handler of the v1 HTTP API (http_api.hpp) works with: the daemon's validated options
// (serve_config.hpp), store, event hub, scheduler and metrics, and the API's own counters and
// caches.
#pragma once

#include <atomic>
#include <cstdint>

#include "service/auth.hpp"
#include "service/disk_reserve.hpp"
#include "service/event_hub.hpp"
#include "service/event_log.hpp"
#include "service/job_body_cache.hpp"
#include "service/metrics.hpp"
#include "service/notifier.hpp"
#include "service/scheduler.hpp"
#include "service/serve_config.hpp"
#include "service/store_names.hpp"

namespace hbake::service {

struct ApiContext {
  ApiContext(const ServeConfig& o, JobStore& s, EventHub& h, Scheduler& sc, Metrics& m, EventLog& l,
             std::atomic<bool>& d, TokenStore* t)
      : options(o),
        store(s),
        hub(h),
        scheduler(sc),
        metrics(m),
        log(l),
        draining(d),
        tokens(t),
        limiter(o.tenant_submissions_per_minute, o.tenant_max_queued),
        disk(o.data_dir) {}
  const ServeConfig& options;  // validated (serve_config.hpp)
  JobStore& store;
  EventHub& hub;
  Scheduler& scheduler;
  Metrics& metrics;
  EventLog& log;  // job events (event_log.hpp)
  std::atomic<bool>& draining;
  TokenStore* tokens;  // null: --auth none (every caller is the anonymous admin)
  TenantLimiter limiter;
  std::atomic<int> streams{0};
  std::atomic<std::int64_t> upload_bytes{0};  // request bodies of POST /v1/jobs being received
  std::atomic<int> renders{0};  // render.png and height.png being made (CPU-bound, bounded)
  JobBodyCache job_bodies;
  DiskReserve disk;                  // room for purge and cancel on a full disk
  const HttpFront* front = nullptr;  // the front the API is mounted on (its connections' metrics)
  Notifier* notifier = nullptr;      // webhooks (notifier.hpp); null: none
};

}  // namespace hbake::service
