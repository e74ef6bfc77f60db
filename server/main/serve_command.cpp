// hbaked serve: the daemon (HTTP API, durable queue, devices), with its options in groups.
#include <memory>
#include <string>

#include "main/command.hpp"
#include "service/service.hpp"
#include "spec/spec_flags.hpp"

namespace hbake::daemon {
namespace {

using service::ServeOptions;

struct ServeFlags {
  ServeOptions options;
  std::string devices = "all";  // split into options.devices once parsed
};

// Where the daemon listens and keeps its jobs.
void add_place_flags(CLI::App& serve, ServeFlags& f) {
  ServeOptions& o = f.options;
  serve.add_option("--listen", o.listen, "host:port (port 0: any free port)")
      ->capture_default_str();
  serve.add_option("--data-dir", o.data_dir, "jobs database, inputs and outputs")
      ->capture_default_str();
  serve
      .add_option("--store", o.store,
                  "job store: sqlite (DATA/jobs.sqlite) or postgresql://USER@HOST:PORT/DB, "
                  "a database the daemons of a farm share")
      ->capture_default_str();
  serve.add_option("--port-file", o.port_file,
                   "where the bound port is written (default DATA/hbaked.port; give each daemon "
                   "of a shared data dir its own)");
  serve
      .add_option("--retain-hours", o.retain_hours,
                  "purge finished jobs (record and files) this many hours after they finished; "
                  "0: keep them forever")
      ->check(CLI::Range(0.0, 1e6))
      ->capture_default_str();
}

// This daemon's part in a farm: its devices, its role and its lease on the jobs it runs.
void add_farm_flags(CLI::App& serve, ServeFlags& f) {
  ServeOptions& o = f.options;
  serve
      .add_option("--heartbeat-seconds", o.heartbeat_seconds,
                  "how often this daemon tells the store it is alive")
      ->capture_default_str();
  serve
      .add_option("--lease-seconds", o.lease_seconds,
                  "a daemon silent this long loses its running jobs to the others")
      ->capture_default_str();
  serve
      .add_option("--max-attempts", o.max_attempts,
                  "claims a job gets before it fails (worker_lost)")
      ->capture_default_str();
  serve
      .add_option("--role", o.role,
                  "all: API and devices; api: the API only (jobs run on the farm's workers); "
                  "worker: devices only, HTTP health and metrics (a farm: --store postgresql://)")
      ->capture_default_str();
  serve
      .add_option("--devices", f.devices,
                  "all, a comma list of device ids/kinds, or none (queue only)")
      ->capture_default_str();
  serve
      .add_option("--drain-seconds", o.drain_seconds,
                  "on SIGTERM, how long running jobs may finish before they are re-queued")
      ->capture_default_str();
}

// What one request, one connection and one tenant may take.
void add_limit_flags(CLI::App& serve, ServeOptions& o) {
  serve.add_option("--max-queue", o.max_queue, "queued jobs before 429")->capture_default_str();
  serve.add_option("--max-upload-mb", o.max_upload_mb, "request body limit")->capture_default_str();
  serve.add_option("--max-pixels", o.max_pixels, "height-map pixel limit")->capture_default_str();
  serve.add_option("--threads", o.threads, "request threads besides event streams")
      ->capture_default_str();
  serve.add_option("--max-streams", o.max_streams, "concurrent event streams")
      ->capture_default_str();
  serve
      .add_option("--header-timeout", o.header_timeout_seconds,
                  "seconds a request's headers may take to arrive")
      ->check(CLI::Range(1, 3600))
      ->capture_default_str();
  serve
      .add_option("--idle-timeout", o.idle_timeout_seconds,
                  "seconds an idle keep-alive connection stays open")
      ->check(CLI::Range(1, 3600))
      ->capture_default_str();
  serve
      .add_option("--min-body-rate", o.min_body_kib_per_second,
                  "KiB/s below which an upload is cut off (after a 5 s grace; 0: no minimum)")
      ->check(CLI::Range(0, 1 << 20))
      ->capture_default_str();
  serve
      .add_option("--min-send-rate", o.min_send_kib_per_second,
                  "KiB/s below which a client reading an answer is cut off (after a 5 s grace; "
                  "0: no minimum)")
      ->check(CLI::Range(0, 1 << 20))
      ->capture_default_str();
  serve
      .add_option("--max-connections-per-ip", o.max_connections_per_ip,
                  "open connections from one address before 503 (0: no cap; behind a proxy, "
                  "raise it or set 0)")
      ->check(CLI::Range(0, 1 << 20))
      ->capture_default_str();
  serve
      .add_option("--max-requests-per-token", o.max_requests_per_token,
                  "requests of one bearer token in flight at once before 429 (0: no cap)")
      ->check(CLI::Range(0, 1 << 20))
      ->capture_default_str();
  serve
      .add_option("--tenant-max-queued", o.tenant_max_queued,
                  "queued jobs per tenant before 429 (0: no limit)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  serve
      .add_option("--tenant-rate", o.tenant_submissions_per_minute,
                  "submissions per minute per tenant before 429 (0: no limit)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  serve
      .add_option("--max-uploads-in-flight-mb", o.max_uploads_in_flight_mb,
                  "request bodies being received at once before 503")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
}

// Who may call, and over what.
void add_access_flags(CLI::App& serve, ServeOptions& o) {
  serve
      .add_option("--auth", o.auth,
                  "none (loopback listen only) or token (every /v1 route needs a bearer token)")
      ->check(CLI::IsMember({"none", "token"}))
      ->capture_default_str();
  serve.add_option("--tls-cert", o.tls_cert, "PEM certificate chain: serve HTTPS")
      ->check(CLI::ExistingFile);
  serve.add_option("--tls-key", o.tls_key, "PEM private key of --tls-cert")
      ->check(CLI::ExistingFile);
}

// What the daemon tells its log (stderr), and how.
void add_log_flags(CLI::App& serve, ServeOptions& o) {
  serve
      .add_option("--log-format", o.log_format,
                  "text, or json: one object per line (time, level, event, job, ...) for Loki "
                  "or ELK")
      ->capture_default_str();
  serve
      .add_option("--log-level", o.log_level, "error, warn or info: the least severe level logged")
      ->capture_default_str();
}

// Webhooks: who a job's notify URL may name, and how calls are signed and retried.
void add_notify_flags(CLI::App& serve, ServeOptions& o) {
  serve
      .add_option("--notify-allow", o.notify_allow,
                  "a host (or host:port) a job's notify URL may name, repeatable or "
                  "comma-separated; none: jobs cannot ask for notifications")
      ->delimiter(',');
  serve
      .add_option("--notify-secret-file", o.notify_secret_file,
                  "file holding the key every notification is signed with (HMAC-SHA256, header "
                  "X-Hbake-Signature); needed with --notify-allow")
      ->check(CLI::ExistingFile);
  serve
      .add_option("--notify-attempts", o.notify_attempts,
                  "tries per notification; the delay between them starts at 1 s and doubles")
      ->capture_default_str();
  serve
      .add_option("--notify-timeout-seconds", o.notify_timeout_seconds,
                  "how long a receiver has to accept the connection, and then to answer")
      ->capture_default_str();
}

int run_serve(ServeFlags& f) {
  f.options.devices = cli::split_list(f.devices);
  service::Service service(f.options);
  service.start(true);
  service.run();
  return 0;
}

}  // namespace

Command add_serve_command(CLI::App& app) {
  auto f = std::make_shared<ServeFlags>();
  CLI::App* serve = app.add_subcommand("serve", "run the bake daemon (HTTP API, durable queue)");
  add_place_flags(*serve, *f);
  add_farm_flags(*serve, *f);
  add_limit_flags(*serve, f->options);
  add_access_flags(*serve, f->options);
  add_log_flags(*serve, f->options);
  add_notify_flags(*serve, f->options);
  return {serve, [f] { return run_serve(*f); }};
}

}  // namespace hbake::daemon
