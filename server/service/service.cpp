#include "service/service.hpp"

#include <signal.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <thread>

#include "bake/pipeline.hpp"
#include "common/durable_file.hpp"
#include "common/error.hpp"
#include "service/data_dir.hpp"
#include "service/http_api.hpp"
#include "service/http_front.hpp"
#include "service/notifier.hpp"
#include "service/store_names.hpp"

namespace hbake::service {

struct Service::Impl {
  explicit Impl(ServeConfig c) : config(std::move(c)), log(config.log_format, config.log_level) {}

  // The start-up steps, in order (Service::start).
  void start_notifier();
  void open_store();
  void open_tokens();
  void start_workers();
  void start_http();
  void reload_tls();

  nlohmann::json heartbeat_info() const;
  void on_store_change(const std::string& id);
  void write_port_file() const;

  const ServeConfig config;
  EventLog log;  // devices and job events on stderr (--log-format, --log-level)
  std::unique_ptr<Notifier> notifier;  // before what tells it: the scheduler, the lease, the API
  std::unique_ptr<DataDirLock> lock;   // first in, last out: held while anything uses the dir
  std::unique_ptr<JobStore> store;
  std::unique_ptr<TokenStore> tokens;
  std::unique_ptr<RetentionSweeper> sweeper;
  EventHub hub;
  Metrics metrics;
  std::atomic<bool> draining{false};
  std::unique_ptr<Scheduler> scheduler;
  std::unique_ptr<LeaseKeeper> lease;  // after the scheduler: retired once its workers stopped
  std::unique_ptr<ApiContext> ctx;
  std::unique_ptr<HttpFront> front;
  int port = 0;
  std::atomic<bool> stopped{false};
  bool handle_signals = false;
  sigset_t signals{};
};

// The data dir, its lock (a SQLite store is one daemon's), the store and the token store; then
// the jobs a crash left running.
void Service::Impl::open_store() {
  create_directories_durably(config.data_dir / "jobs");
  // The SQLite file belongs to one daemon; the daemons of a farm on one PostgreSQL database share
  // a data dir (inputs and maps on NFS or SMB), the store coordinating them.
  if (!config.shared_store) {
    lock = std::make_unique<DataDirLock>(config.data_dir);
    // A folder of jobs beside a missing SQLite file is a lost database, not a fresh one.
    check_store_present(config.data_dir);
  }
  store = open_job_store(config.data_dir, config.store);
  if (config.auth == Auth::token) open_tokens();
  // The only daemon on a SQLite store: whatever it finds running, a crash left running. Run it
  // again (outputs are written atomically, so a half-written file never stands in for a
  // result), or fail it once its attempts are used up. A shared store's running jobs belong to
  // live daemons until their leases expire.
  if (!config.shared_store)
    if (const auto lost =
            store->requeue_lost(std::chrono::milliseconds(0), config.lease.max_attempts);
        !lost.empty()) {
      std::fprintf(stderr, "hbaked: re-queued %zu job(s) that were running\n", lost.size());
      for (const LostJob& j : lost)
        if (j.state == JobState::failed) tell_job_ended(*notifier, *store, j.id);
    }
}

// Webhooks: the HMAC key from --notify-secret-file (read here: validate touches no file).
void Service::Impl::start_notifier() {
  NotifyConfig c = config.notify;
  if (!c.allow.empty()) {
    std::ifstream in(config.notify_secret_file, std::ios::binary);
    c.secret.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    while (!c.secret.empty() && (c.secret.back() == '\n' || c.secret.back() == '\r'))
      c.secret.pop_back();
    if (!in.good() && !in.eof())
      throw Error(ErrorCode::io,
                  "--notify-secret-file " + config.notify_secret_file.string() + ": cannot be read",
                  "notify-secret-file");
    if (c.secret.size() < 16)
      throw Error(ErrorCode::invalid_option,
                  "--notify-secret-file " + config.notify_secret_file.string() +
                      " holds under 16 bytes: a key that short is guessed (openssl rand -hex 32)",
                  "notify-secret-file");
  }
  notifier = std::make_unique<Notifier>(std::move(c), log);
}

void Service::Impl::open_tokens() {
  tokens = std::make_unique<TokenStore>(config.data_dir, config.store);
  if (tokens->count_valid() == 0)
    std::fprintf(stderr,
                 "hbaked: --auth token and no token yet: every /v1 request gets 401 until one "
                 "exists (hbaked token create %s --name NAME --scope submit)\n",
                 config.shared_store ? "--store <this daemon's --store URL>"
                                     : ("--data-dir " + config.data_dir.string()).c_str());
  if (config.tls.cert.empty() && !config.loopback)
    std::fprintf(stderr,
                 "hbaked: warning: tokens travel in clear text without --tls-cert/--tls-key\n");
}

// The scheduler and its devices, the lease on the jobs they run, the farm's changes, retention.
void Service::Impl::start_workers() {
  scheduler = std::make_unique<Scheduler>(*store, hub, metrics, log, config.data_dir,
                                          config.max_pixels, config.lease.max_attempts);
  // Registered before the first claim: another daemon's reaper must see this worker alive.
  lease = std::make_unique<LeaseKeeper>(
      *store, local_worker_id(), [this] { return heartbeat_info(); }, config.lease,
      [this](const LostJob& lost) {
        hub.publish(lost.id, lost.state, 0.0, "", -1);
        if (lost.state == JobState::failed) tell_job_ended(*notifier, *store, lost.id);
        if (scheduler) scheduler->notify();
      });
  scheduler->set_notifier(notifier.get());
  scheduler->start(config.devices);
  for (const auto& d : scheduler->devices()) log.device(d.id, d.name, d.kind);
  store->watch([this](const std::string& id) { on_store_change(id); });
  if (config.retain)
    sweeper = std::make_unique<RetentionSweeper>(*store, config.data_dir, *config.retain);
}

// What this daemon's heartbeat tells the farm: where it listens, its devices and their jobs.
nlohmann::json Service::Impl::heartbeat_info() const {
  nlohmann::json devices = nlohmann::json::array();
  if (scheduler)
    for (const auto& d : scheduler->devices())
      devices.push_back({{"id", d.id},
                         {"name", d.name},
                         {"kind", d.kind},
                         {"ready", d.ready},
                         {"job", d.job},
                         {"quarantined", d.quarantined},
                         {"failures_in_a_row", d.failures},
                         {"failed_attempts", d.failed},
                         {"last_error", d.last_error}});
  return nlohmann::json{{"listen", config.listen}, {"devices", devices}};
}

// The farm's other daemons at work: a queued job wakes the idle workers here, and the state and
// progress of a job running elsewhere reach this daemon's event streams at once.
void Service::Impl::on_store_change(const std::string& id) {
  if (scheduler->runs(id)) return;  // its own events come from the worker
  const auto job = store->get(id);
  if (!job) return;
  if (job->state == JobState::queued) {
    scheduler->notify();
    // A new submission elsewhere: no stream here can be waiting for its events yet (a stream
    // starts from the store), and a deep queue must not fill the hub. A job the hub already
    // follows (re-queued after a run) is published.
    if (hub.latest(id) == 0) return;
  }
  hub.publish(id, job->state, job->progress, job->stage, job->eta_seconds);
}

// The API on the front, bound; the bound port written down.
void Service::Impl::start_http() {
  ctx = std::make_unique<ApiContext>(config, *store, hub, *scheduler, metrics, log, draining,
                                     tokens.get());
  front = std::make_unique<HttpFront>(config.front, config.handlers(), config.tls);
  ctx->front = front.get();
  ctx->notifier = notifier.get();
  mount_api(*front, *ctx);
  port = front->bind(config.host, config.port);
  write_port_file();
}

// The bound port, for tools and tests that asked for port 0.
void Service::Impl::write_port_file() const {
  if (FILE* f = std::fopen(config.port_file.c_str(), "w")) {
    std::fprintf(f, "%d\n", port);
    std::fclose(f);
  } else {
    std::fprintf(stderr, "hbaked: warning: cannot write the port to %s: %s\n",
                 config.port_file.c_str(), std::strerror(errno));
  }
}

// SIGHUP: the certificate and key are read again (a renewed certificate takes effect without a
// restart); a pair that does not load leaves the current one serving, and says why.
void Service::Impl::reload_tls() {
  if (!front->tls()) {
    log.write(LogLevel::info, "tls_reload", "", {{"reloaded", false}},
              "SIGHUP: plain HTTP, no certificate to reload");
    return;
  }
  try {
    front->reload_tls();
    log.write(LogLevel::info, "tls_reload", "",
              {{"reloaded", true}, {"cert", config.tls.cert}, {"key", config.tls.key}},
              "SIGHUP: certificate " + config.tls.cert + " and key " + config.tls.key +
                  " reloaded; new connections use them");
  } catch (const Error& e) {
    log.write(LogLevel::error, "tls_reload", "", {{"reloaded", false}, {"error", e.what()}},
              std::string("SIGHUP: certificate not reloaded, the current one stays: ") + e.what());
  }
}

Service::Service(const ServeOptions& options) : impl_(std::make_unique<Impl>(validate(options))) {}

Service::~Service() {
  stop();
}

void Service::start(bool handle_signals) {
  Impl& s = *impl_;
  // A client that hangs up mid-response must not kill the daemon: writes then fail with EPIPE.
  std::signal(SIGPIPE, SIG_IGN);
  if (handle_signals) {
    sigemptyset(&s.signals);
    sigaddset(&s.signals, SIGTERM);
    sigaddset(&s.signals, SIGINT);
    sigaddset(&s.signals, SIGHUP);
    pthread_sigmask(SIG_BLOCK, &s.signals, nullptr);
    s.handle_signals = true;
  }
  s.start_notifier();
  s.open_store();
  s.start_workers();
  s.start_http();
}

int Service::port() const {
  return impl_->port;
}

void Service::run() {
  Impl& s = *impl_;
  std::thread signal_thread;
  if (s.handle_signals) {
    signal_thread = std::thread([this, set = s.signals] {
      int sig = 0;
      while (sigwait(&set, &sig) == 0) {
        if (sig == SIGHUP) {
          impl_->reload_tls();
          continue;
        }
        if (sig == SIGTERM || sig == SIGINT) {
          const std::string name = sig == SIGTERM ? "SIGTERM" : "SIGINT";
          impl_->log.write(LogLevel::info, "draining", "", {{"signal", name}}, name + ": draining");
          stop();
          return;
        }
      }
    });
  }
  const std::string url = std::string(s.front->tls() ? "https" : "http") + "://" + s.config.host +
                          ":" + std::to_string(s.port);
  s.log.write(LogLevel::info, "listening", "",
              {{"url", url}, {"data_dir", s.config.data_dir.string()}},
              "listening on " + url + " (data in " + s.config.data_dir.string() + ")");
  s.front->serve();
  if (signal_thread.joinable()) {
    // Stopped some other way: wake the signal thread (it drains again, which is a no-op).
    pthread_kill(signal_thread.native_handle(), SIGTERM);
    signal_thread.join();
  }
}

void Service::stop() {
  Impl& s = *impl_;
  if (s.stopped.exchange(true)) return;
  s.draining = true;                // new submissions get 503 + Retry-After from here on
  if (s.store) s.store->unwatch();  // its callback reads the scheduler and the hub
  s.sweeper.reset();
  if (s.scheduler) s.scheduler->drain(s.config.drain);
  s.lease.reset();   // retired: nothing of this daemon runs any more
  s.hub.shutdown();  // event streams end
  if (s.front) s.front->shutdown();
}

}  // namespace hbake::service
