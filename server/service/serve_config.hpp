// `hbaked serve`'s options once checked: typed (enums, a parsed host and port, std::chrono
// durations, the front's and the lease's own option structs) and consistent, every rule on the
// daemon's flags in one function, validate(). The daemon (service.hpp), the HTTP API
// (api_context.hpp), the front, the scheduler and the lease read this, never the raw ServeOptions.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "service/event_log.hpp"
#include "service/front_limits.hpp"
#include "service/notifier.hpp"
#include "service/serve_options.hpp"
#include "service/store_names.hpp"

namespace hbake::service {

// --role: all: API and devices; api: the API only (jobs run on the farm's workers); worker:
// devices only (HTTP: /livez, /readyz, /metrics).
enum class Role { all, api, worker };
// --auth: none (a loopback listen only) or token (auth.hpp).
enum class Auth { none, token };

// Made by validate(), which fills every field: the defaults are ServeOptions' (serve_options.hpp).
struct ServeConfig {
  std::string listen;     // as given, for messages and the heartbeat's info
  std::string host;       // --listen's host, as given ("[::1]" keeps its brackets)
  int port = 0;           // 0..65535; 0: any free port
  bool loopback = false;  // every address `host` names is a loopback one
  std::filesystem::path data_dir;
  std::string store;                // "sqlite" or a PostgreSQL URL (store/open_store.hpp)
  bool shared_store = false;        // a PostgreSQL URL: a database the daemons of a farm share
  std::filesystem::path port_file;  // --port-file, else DATA/hbaked.port
  Role role = Role::all;
  Auth auth = Auth::none;
  // {"all"}, {"none"} (queue only: always for --role api), or device ids / kinds; never empty.
  std::vector<std::string> devices;
  TlsFiles tls;  // both set (HTTPS) or both empty

  // Limits: the API's (api_admission.cpp), the front's (http_front.hpp) and the scheduler's.
  int max_queue = 0;
  int max_upload_mb = 0;
  std::int64_t max_pixels = 0;
  int threads = 0;
  int max_streams = 0;
  int tenant_max_queued = 0;              // 0: no limit
  int tenant_submissions_per_minute = 0;  // 0: no limit
  int max_uploads_in_flight_mb = 0;
  FrontLimits front;  // header_timeout, idle_timeout, min_body_bytes_per_second from the flags

  LeaseOptions lease;  // heartbeat, lease (at least twice the heartbeat), max_attempts (>= 1)
  std::chrono::seconds drain{0};                    // on SIGTERM, for running jobs to finish
  std::optional<std::chrono::milliseconds> retain;  // nullopt: finished jobs are kept forever

  LogFormat log_format = LogFormat::text;  // --log-format (event_log.hpp)
  LogLevel log_level = LogLevel::info;     // --log-level

  // Webhooks: allow (lower case), attempts, timeout; `secret` is empty here: the daemon reads it
  // from notify_secret_file when it starts (validate touches no file).
  NotifyConfig notify;
  std::filesystem::path notify_secret_file;

  // Request handler threads of the front: every SSE stream holds one for its whole life.
  int handlers() const { return threads + max_streams; }
};

// Checks every rule on the daemon's options and converts them; throws
// Error(ErrorCode::invalid_option) whose message names the flag at fault ("--role ...") and whose
// field() is that flag without its dashes ("role"). Touches no file (it resolves --listen's host).
ServeConfig validate(const ServeOptions& options);

}  // namespace hbake::service
