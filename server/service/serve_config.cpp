#include "service/serve_config.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>

#include "common/error.hpp"
#include "service/http_front.hpp"

namespace hbake::service {
namespace {

// `flag` without its dashes: the error's field; the message names it with them.
[[noreturn]] void refuse(const std::string& flag, const std::string& message) {
  throw Error(ErrorCode::invalid_option, message, flag);
}

std::string number(double value) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", value);
  return buf;
}

template <class Int>
Int in_range(Int value, Int low, Int high, const std::string& flag) {
  if (value < low || value > high)
    refuse(flag, "--" + flag + " must be " + std::to_string(low) + " to " + std::to_string(high) +
                     ", not " + std::to_string(value));
  return value;
}

template <class Int>
Int at_least(Int value, Int low, const std::string& flag) {
  if (value < low)
    refuse(flag, "--" + flag + " must be at least " + std::to_string(low) + ", not " +
                     std::to_string(value));
  return value;
}

// Whole milliseconds of a flag in seconds: finite, not negative, and small enough to convert.
std::chrono::milliseconds milliseconds_of(double seconds, const std::string& flag) {
  if (!(seconds >= 0 && seconds <= 1e9))
    refuse(flag, "--" + flag + " must be 0 to 1e9 seconds, not " + number(seconds));
  return std::chrono::milliseconds(std::llround(seconds * 1000));
}

// --listen: host:port (the last colon splits, so "[::1]:8080" works), a port 0..65535; --auth,
// since without tokens only this machine may reach the port; --tls-cert and --tls-key together.
void read_listen(const ServeOptions& o, ServeConfig& c) {
  const auto colon = o.listen.rfind(':');
  if (colon == std::string::npos)
    refuse("listen", "--listen wants host:port, got '" + o.listen + "'");
  const std::string port = o.listen.substr(colon + 1);
  const char* end = port.data() + port.size();
  int value = -1;
  const auto parsed = std::from_chars(port.data(), end, value);
  if (port.empty() || parsed.ec != std::errc() || parsed.ptr != end || value < 0 || value > 65535)
    refuse("listen", "--listen: bad port in '" + o.listen + "'");
  c.listen = o.listen;
  c.host = o.listen.substr(0, colon);
  c.port = value;
  c.loopback = is_loopback_host(c.host);

  if (o.auth == "none")
    c.auth = Auth::none;
  else if (o.auth == "token")
    c.auth = Auth::token;
  else
    refuse("auth", "--auth is none or token, not '" + o.auth + "'");
  // Without tokens anyone who reaches the port may submit, read and cancel every job.
  if (c.auth == Auth::none && !c.loopback)
    refuse("listen",
           "--listen " + o.listen +
               " is reachable from other machines, and --auth none would let anyone there "
               "submit, read and cancel every job: add --auth token (create tokens with "
               "'hbaked token create --data-dir " +
               o.data_dir + " --name NAME --scope submit') or listen on 127.0.0.1");
  if (o.tls_cert.empty() != o.tls_key.empty())
    refuse(o.tls_cert.empty() ? "tls-cert" : "tls-key",
           std::string("TLS needs both --tls-cert and --tls-key (") +
               (o.tls_cert.empty() ? "--tls-cert" : "--tls-key") + " is missing)");
  c.tls = {o.tls_cert, o.tls_key};
}

// --data-dir, --store, --port-file, --role and --devices: where the jobs live and what this
// daemon does with them.
void read_place_and_role(const ServeOptions& o, ServeConfig& c) {
  if (o.data_dir.empty()) refuse("data-dir", "--data-dir is empty");
  c.data_dir = o.data_dir;
  c.port_file =
      o.port_file.empty() ? c.data_dir / "hbaked.port" : std::filesystem::path(o.port_file);
  c.store = o.store.empty() ? "sqlite" : o.store;
  c.shared_store = store::is_postgres_url(c.store);
  if (!c.shared_store && c.store != "sqlite")
    refuse("store",
           "--store is sqlite (DATA/jobs.sqlite, the default) or a PostgreSQL URL "
           "(postgresql://USER@HOST:PORT/DATABASE), not '" +
               o.store + "'");

  if (o.role == "all")
    c.role = Role::all;
  else if (o.role == "api")
    c.role = Role::api;
  else if (o.role == "worker")
    c.role = Role::worker;
  else
    refuse("role", "--role is all, api or worker, not '" + o.role + "'");
  using List = std::vector<std::string>;
  c.devices = o.devices;
  if (c.role == Role::api) {
    if (o.devices != List{"all"} && o.devices != List{"none"})
      refuse("role", "--role api runs no device: leave out --devices (or use --role all)");
    c.devices = {"none"};
  }
  if (c.role == Role::worker && o.devices == List{"none"})
    refuse("role", "--role worker with --devices none would do nothing");
  if (c.role != Role::all && !c.shared_store)
    refuse("role", "--role " + o.role +
                       " is for a farm: it needs a store the daemons share (--store "
                       "postgresql://...)");
  if (c.devices.empty()) refuse("devices", "no device selected (--devices is empty)");
  if (c.devices.size() > 1)
    for (const auto& d : c.devices)
      if (d == "all" || d == "none")
        refuse("devices", "--devices " + d + " stands alone, not in a list of devices");
}

// What one request, one connection and one tenant may take.
void read_limits(const ServeOptions& o, ServeConfig& c) {
  c.max_queue = at_least(o.max_queue, 0, "max-queue");
  c.max_upload_mb = at_least(o.max_upload_mb, 0, "max-upload-mb");
  c.max_pixels = at_least(o.max_pixels, std::int64_t{1}, "max-pixels");
  c.threads = in_range(o.threads, 1, 100'000, "threads");
  c.max_streams = in_range(o.max_streams, 0, 100'000, "max-streams");
  c.tenant_max_queued = at_least(o.tenant_max_queued, 0, "tenant-max-queued");
  c.tenant_submissions_per_minute = at_least(o.tenant_submissions_per_minute, 0, "tenant-rate");
  c.max_uploads_in_flight_mb = at_least(o.max_uploads_in_flight_mb, 1, "max-uploads-in-flight-mb");
  c.front.header_timeout =
      std::chrono::seconds(in_range(o.header_timeout_seconds, 1, 3600, "header-timeout"));
  c.front.idle_timeout =
      std::chrono::seconds(in_range(o.idle_timeout_seconds, 1, 3600, "idle-timeout"));
  c.front.max_body_bytes = static_cast<std::size_t>(c.max_upload_mb) << 20;
  c.front.body_budget_bytes = static_cast<std::size_t>(c.max_uploads_in_flight_mb) << 20;
  c.front.min_body_bytes_per_second =
      static_cast<std::size_t>(in_range(o.min_body_kib_per_second, 0, 1 << 20, "min-body-rate")) *
      1024;
  c.front.min_send_bytes_per_second =
      static_cast<std::size_t>(in_range(o.min_send_kib_per_second, 0, 1 << 20, "min-send-rate")) *
      1024;
  c.front.max_connections_per_ip =
      in_range(o.max_connections_per_ip, 0, 1 << 20, "max-connections-per-ip");
  c.front.max_requests_per_credential =
      in_range(o.max_requests_per_token, 0, 1 << 20, "max-requests-per-token");
}

// The lease on the jobs this daemon runs, the drain's grace and the retention of finished jobs.
void read_timings(const ServeOptions& o, ServeConfig& c) {
  c.lease.heartbeat = milliseconds_of(o.heartbeat_seconds, "heartbeat-seconds");
  if (c.lease.heartbeat < std::chrono::milliseconds(10))
    refuse("heartbeat-seconds",
           "--heartbeat-seconds must be at least 0.01, not " + number(o.heartbeat_seconds));
  c.lease.lease = milliseconds_of(o.lease_seconds, "lease-seconds");
  if (c.lease.lease < 2 * c.lease.heartbeat)
    refuse("lease-seconds", "--lease-seconds must be at least twice --heartbeat-seconds (" +
                                number(o.heartbeat_seconds) + "), not " + number(o.lease_seconds));
  c.lease.max_attempts = at_least(o.max_attempts, 1, "max-attempts");
  c.drain = std::chrono::seconds(at_least(o.drain_seconds, 0, "drain-seconds"));
  if (!(o.retain_hours >= 0 && o.retain_hours <= 1e6))
    refuse("retain-hours", "--retain-hours must be 0 to 1e6, not " + number(o.retain_hours));
  if (o.retain_hours > 0)
    c.retain = std::chrono::milliseconds(std::llround(o.retain_hours * 3.6e6));
}

// --log-format and --log-level: how the event log (event_log.hpp) writes, and how much.
void read_logging(const ServeOptions& o, ServeConfig& c) {
  if (o.log_format == "text")
    c.log_format = LogFormat::text;
  else if (o.log_format == "json")
    c.log_format = LogFormat::json;
  else
    refuse("log-format", "--log-format is text or json, not '" + o.log_format + "'");
  if (o.log_level == "error")
    c.log_level = LogLevel::error;
  else if (o.log_level == "warn")
    c.log_level = LogLevel::warn;
  else if (o.log_level == "info")
    c.log_level = LogLevel::info;
  else
    refuse("log-level", "--log-level is error, warn or info, not '" + o.log_level + "'");
}

// --notify-allow, --notify-secret-file, --notify-attempts, --notify-timeout-seconds.
void read_notify(const ServeOptions& o, ServeConfig& c) {
  for (const std::string& raw : o.notify_allow) {
    std::string host = raw;
    std::transform(host.begin(), host.end(), host.begin(),
                   [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
    const bool plain = !host.empty() && host.find_first_of("/@?# ") == std::string::npos &&
                       host.find("://") == std::string::npos;
    if (!plain)
      refuse("notify-allow",
             "--notify-allow takes a host or host:port (no scheme or path), not '" + raw + "'");
    c.notify.allow.push_back(host);
  }
  c.notify_secret_file = o.notify_secret_file;
  if (!c.notify.allow.empty() && o.notify_secret_file.empty())
    refuse("notify-secret-file",
           "--notify-allow needs --notify-secret-file: every notification is signed with the "
           "key in that file (HMAC-SHA256), so a receiver can tell it came from this farm");
  if (o.notify_attempts < 1 || o.notify_attempts > 20)
    refuse("notify-attempts",
           "--notify-attempts must be 1 to 20, not " + std::to_string(o.notify_attempts));
  c.notify.attempts = o.notify_attempts;
  if (!(o.notify_timeout_seconds >= 0.1 && o.notify_timeout_seconds <= 300))
    refuse("notify-timeout-seconds",
           "--notify-timeout-seconds must be 0.1 to 300, not " + number(o.notify_timeout_seconds));
  c.notify.timeout = milliseconds_of(o.notify_timeout_seconds, "notify-timeout-seconds");
}

}  // namespace

ServeConfig validate(const ServeOptions& options) {
  ServeConfig config;
  read_listen(options, config);
  read_place_and_role(options, config);
  read_limits(options, config);
  read_timings(options, config);
  read_logging(options, config);
  read_notify(options, config);
  return config;
}

}  // namespace hbake::service
