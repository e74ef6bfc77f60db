#include "service/service.hpp"

#include <signal.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <thread>

#include "bake/pipeline.hpp"
#include "common/durable_file.hpp"
#include "common/error.hpp"
#include "service/data_dir.hpp"
#include "service/http_api.hpp"
#include "service/http_front.hpp"
#include "service/store_names.hpp"

namespace hbake::service {

struct Service::Impl {
  explicit Impl(ServeOptions o) : options(std::move(o)) {}

  ServeOptions options;
  std::unique_ptr<DataDirLock> lock;  // first in, last out: held while anything uses the dir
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
  std::string host;
  int port = 0;
  std::atomic<bool> stopped{false};
  bool handle_signals = false;
  sigset_t signals{};
};

Service::Service(ServeOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}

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
    pthread_sigmask(SIG_BLOCK, &s.signals, nullptr);
    s.handle_signals = true;
  }
  const auto colon = s.options.listen.rfind(':');
  if (colon == std::string::npos)
    throw Error(ErrorCode::invalid_spec, "--listen wants host:port, got '" + s.options.listen + "'",
                "listen");
  s.host = s.options.listen.substr(0, colon);
  if (s.options.auth != "none" && s.options.auth != "token")
    throw Error(ErrorCode::invalid_spec, "--auth is none or token, not '" + s.options.auth + "'",
                "auth");
  // Without tokens anyone who reaches the port may submit, read and cancel every job: only
  // this machine may reach it then.
  if (s.options.auth == "none" && !is_loopback_host(s.host))
    throw Error(ErrorCode::invalid_spec,
                "--listen " + s.options.listen +
                    " is reachable from other machines, and --auth none would let anyone there "
                    "submit, read and cancel every job: add --auth token (create tokens with "
                    "'hbaked token create --data-dir " +
                    s.options.data_dir + " --name NAME --scope submit') or listen on 127.0.0.1",
                "listen");
  int wanted = 0;
  try {
    wanted = std::stoi(s.options.listen.substr(colon + 1));
  } catch (const std::exception&) {
    throw Error(ErrorCode::invalid_spec, "--listen: bad port in '" + s.options.listen + "'",
                "listen");
  }
  const std::filesystem::path data_dir(s.options.data_dir);
  create_directories_durably(data_dir / "jobs");
  if (s.options.role != "all" && s.options.role != "api" && s.options.role != "worker")
    throw Error(ErrorCode::invalid_spec,
                "--role is all, api or worker, not '" + s.options.role + "'", "role");
  if (s.options.role == "api") {
    if (s.options.devices != std::vector<std::string>{"all"} &&
        s.options.devices != std::vector<std::string>{"none"})
      throw Error(ErrorCode::invalid_spec,
                  "--role api runs no device: leave out --devices (or use --role all)", "role");
    s.options.devices = {"none"};
  }
  if (s.options.role == "worker" && s.options.devices == std::vector<std::string>{"none"})
    throw Error(ErrorCode::invalid_spec, "--role worker with --devices none would do nothing",
                "role");
  const bool shared_store = store::is_postgres_url(s.options.store);
  if (s.options.role != "all" && !shared_store)
    throw Error(ErrorCode::invalid_spec,
                "--role " + s.options.role +
                    " is for a farm: it needs a store the daemons share (--store postgresql://...)",
                "role");
  // The SQLite file belongs to one daemon; the daemons of a farm on one PostgreSQL database share
  // a data dir (inputs and maps on NFS or SMB), the store coordinating them.
  if (!shared_store) {
    s.lock = std::make_unique<DataDirLock>(data_dir);
    // A folder of jobs beside a missing SQLite file is a lost database, not a fresh one.
    check_store_present(data_dir);
  }
  s.store = open_job_store(data_dir, s.options.store);
  if (s.options.auth == "token") {
    s.tokens = std::make_unique<TokenStore>(s.options.data_dir, s.options.store);
    if (s.tokens->count_valid() == 0)
      std::fprintf(stderr,
                   "hbaked: --auth token and no token yet: every /v1 request gets 401 until one "
                   "exists (hbaked token create %s --name NAME --scope submit)\n",
                   shared_store ? "--store <this daemon's --store URL>"
                                : ("--data-dir " + s.options.data_dir).c_str());
    if (s.options.tls_cert.empty() && !is_loopback_host(s.host))
      std::fprintf(stderr,
                   "hbaked: warning: tokens travel in clear text without --tls-cert/--tls-key\n");
  }
  LeaseOptions lease;
  lease.heartbeat = std::chrono::milliseconds(std::llround(s.options.heartbeat_seconds * 1000));
  lease.lease = std::chrono::milliseconds(std::llround(s.options.lease_seconds * 1000));
  lease.max_attempts = s.options.max_attempts;
  if (lease.heartbeat.count() < 10 || lease.lease < 2 * lease.heartbeat || lease.max_attempts < 1)
    throw Error(ErrorCode::invalid_spec,
                "--lease-seconds must be at least twice --heartbeat-seconds (at least 0.01 s), "
                "and --max-attempts at least 1",
                "lease");
  // The only daemon on a SQLite store: whatever it finds running, a crash left running. Run it
  // again (outputs are written atomically, so a half-written file never stands in for a
  // result), or fail it once its attempts are used up. A shared store's running jobs belong to
  // live daemons until their leases expire.
  if (!shared_store)
    if (const auto lost = s.store->requeue_lost(std::chrono::milliseconds(0), lease.max_attempts);
        !lost.empty())
      std::fprintf(stderr, "hbaked: re-queued %zu job(s) that were running\n", lost.size());
  s.scheduler = std::make_unique<Scheduler>(*s.store, s.hub, s.metrics, s.options.data_dir,
                                            s.options.max_pixels);
  // Registered before the first claim: another daemon's reaper must see this worker alive.
  s.lease = std::make_unique<LeaseKeeper>(
      *s.store, local_worker_id(),
      [&s] {
        nlohmann::json devices = nlohmann::json::array();
        if (s.scheduler)
          for (const auto& d : s.scheduler->devices())
            devices.push_back({{"id", d.id},
                               {"name", d.name},
                               {"kind", d.kind},
                               {"ready", d.ready},
                               {"job", d.job}});
        return nlohmann::json{{"listen", s.options.listen}, {"devices", devices}};
      },
      lease,
      [&s](const LostJob& lost) {
        s.hub.publish(lost.id, lost.state, 0.0, "", -1);
        if (s.scheduler) s.scheduler->notify();
      });
  s.scheduler->start(s.options.devices);
  // The farm's other daemons at work: a queued job wakes the idle workers here, and the state and
  // progress of a job running elsewhere reach this daemon's event streams at once.
  s.store->watch([&s](const std::string& id) {
    if (s.scheduler->runs(id)) return;  // its own events come from the worker
    const auto job = s.store->get(id);
    if (!job) return;
    if (job->state == JobState::queued) {
      s.scheduler->notify();
      // A new submission elsewhere: no stream here can be waiting for its events yet (a stream
      // starts from the store), and a deep queue must not fill the hub. A job the hub already
      // follows (re-queued after a run) is published.
      if (s.hub.latest(id) == 0) return;
    }
    s.hub.publish(id, job->state, job->progress, job->stage, job->eta_seconds);
  });
  if (s.options.retain_hours > 0)
    s.sweeper = std::make_unique<RetentionSweeper>(
        *s.store, data_dir,
        std::chrono::milliseconds(static_cast<std::int64_t>(s.options.retain_hours * 3.6e6)));
  s.ctx = std::make_unique<ApiContext>(s.options, *s.store, s.hub, *s.scheduler, s.metrics,
                                       s.draining, s.tokens.get());
  // Every SSE stream holds a handler thread for its whole life: size the pool for both.
  FrontLimits limits;
  limits.header_timeout = std::chrono::seconds(s.options.header_timeout_seconds);
  limits.idle_timeout = std::chrono::seconds(s.options.idle_timeout_seconds);
  limits.min_body_bytes_per_second =
      static_cast<std::size_t>(s.options.min_body_kib_per_second) * 1024;
  s.front = std::make_unique<HttpFront>(limits, s.options.threads + s.options.max_streams,
                                        TlsFiles{s.options.tls_cert, s.options.tls_key});
  mount_api(*s.front, *s.ctx);
  s.port = s.front->bind(s.host, wanted);
  // The bound port, for tools and tests that asked for port 0.
  const auto port_file = s.options.port_file.empty()
                             ? std::filesystem::path(s.options.data_dir) / "hbaked.port"
                             : std::filesystem::path(s.options.port_file);
  if (FILE* f = std::fopen(port_file.c_str(), "w")) {
    std::fprintf(f, "%d\n", s.port);
    std::fclose(f);
  } else {
    std::fprintf(stderr, "hbaked: warning: cannot write the port to %s: %s\n", port_file.c_str(),
                 std::strerror(errno));
  }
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
        if (sig == SIGTERM || sig == SIGINT) {
          std::fprintf(stderr, "hbaked: %s: draining\n", sig == SIGTERM ? "SIGTERM" : "SIGINT");
          stop();
          return;
        }
      }
    });
  }
  std::fprintf(stderr, "hbaked: listening on %s://%s:%d (data in %s)\n",
               s.front->tls() ? "https" : "http", s.host.c_str(), s.port,
               s.options.data_dir.c_str());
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
  if (s.scheduler) s.scheduler->drain(std::chrono::seconds(s.options.drain_seconds));
  s.lease.reset();   // retired: nothing of this daemon runs any more
  s.hub.shutdown();  // event streams end
  if (s.front) s.front->shutdown();
}

}  // namespace hbake::service
