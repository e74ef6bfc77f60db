// What `hbaked serve` is told (its flags), raw: strings and numbers as the command line
// (server/main/serve_command.cpp) fills them. The daemon reads them only through validate()
// (serve_config.hpp), which checks every rule on them once and gives the typed ServeConfig it runs
// on.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace hbake::service {

struct ServeOptions {
  std::string listen = "127.0.0.1:8080";  // host:port; port 0 picks a free one
  std::string data_dir = "./var";
  std::string store = "sqlite";  // sqlite (DATA/jobs.sqlite) | postgresql://... (job_store.hpp)
  std::vector<std::string> devices = {"all"};  // {"all"}, or device ids / kinds
  int max_queue = 1000;                        // queued jobs before 429
  int max_upload_mb = 256;
  std::int64_t max_pixels = std::int64_t{1} << 26;  // 8192 x 8192
  int threads = 8;                                  // request handlers, besides SSE streams
  int max_streams = 32;                             // concurrent SSE subscribers
  int drain_seconds = 10;                           // grace for running jobs on SIGTERM
  int header_timeout_seconds = 10;                  // a request's headers must arrive within this
  int idle_timeout_seconds = 5;           // an idle keep-alive connection is closed after this
  int min_body_kib_per_second = 16;       // a body slower than this (after 5 s) is cut off
  int min_send_kib_per_second = 16;       // a reader slower than this (after 5 s) is cut off
  int max_connections_per_ip = 512;       // open connections from one address (0: no cap)
  int max_requests_per_token = 64;        // one credential's requests in flight (0: no cap)
  std::string tls_cert, tls_key;          // PEM files: serve HTTPS
  std::string auth = "none";              // none (loopback only) | token (service/auth.hpp)
  int tenant_max_queued = 0;              // queued jobs per tenant before 429 (0: no limit)
  int tenant_submissions_per_minute = 0;  // per tenant, before 429 (0: no limit)
  int max_uploads_in_flight_mb = 1024;    // bodies being received at once, before 503
  double retain_hours = 0;  // finished jobs older than this are purged with their files; 0: never
  double heartbeat_seconds = 2;  // how often this daemon heartbeats to the store (lease_keeper.hpp)
  double lease_seconds = 10;     // a worker silent this long loses its running jobs
  int max_attempts = 3;          // claims a job gets before it fails (worker_lost)
  std::string port_file;         // where the bound port is written; "": DATA/hbaked.port
  // all: API and devices; api: the API only (no device: jobs run on the farm's workers);
  // worker: devices only (HTTP: /livez, /readyz, /metrics).
  std::string role = "all";
  std::string log_format = "text";  // text | json (one object per line: service/event_log.hpp)
  std::string log_level = "info";   // error | warn | info
  // Webhooks (notifier.hpp): the hosts ("host" or "host:port") a job's notify URL may name;
  // empty: none. The HMAC key's file (required with hosts), tries per notification, the timeout.
  std::vector<std::string> notify_allow;
  std::string notify_secret_file;
  int notify_attempts = 5;
  double notify_timeout_seconds = 10;
};

}  // namespace hbake::service
