#include "service/service.hpp"

#include <httplib.h>
#include <signal.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <thread>

#include "bake/oneshot.hpp"
#include "common/error.hpp"
#include "service/data_dir.hpp"
#include "service/http_api.hpp"

namespace hbake::service {

struct Service::Impl {
  explicit Impl(ServeOptions o) : options(std::move(o)) {}

  ServeOptions options;
  std::unique_ptr<DataDirLock> lock;  // first in, last out: held while anything uses the dir
  std::unique_ptr<JobStore> store;
  std::unique_ptr<RetentionSweeper> sweeper;
  EventHub hub;
  Metrics metrics;
  std::atomic<bool> draining{false};
  std::unique_ptr<Scheduler> scheduler;
  std::unique_ptr<ApiContext> ctx;
  httplib::Server server;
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
  int wanted = 0;
  try {
    wanted = std::stoi(s.options.listen.substr(colon + 1));
  } catch (const std::exception&) {
    throw Error(ErrorCode::invalid_spec, "--listen: bad port in '" + s.options.listen + "'",
                "listen");
  }
  const std::filesystem::path data_dir(s.options.data_dir);
  create_directories_durably(data_dir / "jobs");
  s.lock = std::make_unique<DataDirLock>(data_dir);
  check_store_present(data_dir);
  s.store = open_job_store(data_dir);
  // A crash left these running: run them again (their outputs are written atomically, so a
  // half-written file never stands in for a result).
  if (const int n = s.store->requeue_running(); n > 0)
    std::fprintf(stderr, "hbaked: re-queued %d job(s) that were running\n", n);
  s.scheduler = std::make_unique<Scheduler>(*s.store, s.hub, s.metrics, s.options.data_dir,
                                            s.options.max_pixels);
  s.scheduler->start(s.options.devices);
  if (s.options.retain_hours > 0)
    s.sweeper = std::make_unique<RetentionSweeper>(
        *s.store, data_dir,
        std::chrono::milliseconds(static_cast<std::int64_t>(s.options.retain_hours * 3.6e6)));
  s.ctx =
      std::make_unique<ApiContext>(s.options, *s.store, s.hub, *s.scheduler, s.metrics, s.draining);
  // Every SSE stream holds a pool thread for its whole life: size the pool for both.
  const int pool = s.options.threads + s.options.max_streams;
  s.server.new_task_queue = [pool] { return new httplib::ThreadPool(pool); };
  s.server.set_keep_alive_timeout(1);
  s.server.set_read_timeout(30);
  s.server.set_write_timeout(30);
  mount_api(s.server, *s.ctx);
  if (wanted == 0) {
    s.port = s.server.bind_to_any_port(s.host);
  } else {
    s.port = s.server.bind_to_port(s.host, wanted) ? wanted : -1;
  }
  if (s.port <= 0) throw Error(ErrorCode::io, "cannot listen on " + s.options.listen);
  // The bound port, for tools and tests that asked for port 0.
  const auto port_file = std::filesystem::path(s.options.data_dir) / "hbaked.port";
  if (FILE* f = std::fopen(port_file.c_str(), "w")) {
    std::fprintf(f, "%d\n", s.port);
    std::fclose(f);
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
  std::fprintf(stderr, "hbaked: listening on http://%s:%d (data in %s)\n", s.host.c_str(), s.port,
               s.options.data_dir.c_str());
  s.server.listen_after_bind();
  if (signal_thread.joinable()) {
    // Stopped some other way: wake the signal thread (it drains again, which is a no-op).
    pthread_kill(signal_thread.native_handle(), SIGTERM);
    signal_thread.join();
  }
}

void Service::stop() {
  Impl& s = *impl_;
  if (s.stopped.exchange(true)) return;
  s.draining = true;  // new submissions get 503 + Retry-After from here on
  s.sweeper.reset();
  if (s.scheduler) s.scheduler->drain(std::chrono::seconds(s.options.drain_seconds));
  s.hub.shutdown();  // event streams end
  s.server.stop();
}

}  // namespace hbake::service
