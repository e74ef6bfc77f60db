// libFuzzer target: raw request bytes, as one connection's input, through the daemon's real
// request parser, pre-routing checks and routes (HttpFront::handle_bytes over mount_api), with a
// real SQLite job store in a scratch dir and a queue-only scheduler (jobs are accepted, decoded
// and stored, never baked). Every answer must be a well-formed HTTP/1.1 response, never a 500,
// and every JSON body must parse; nothing may escape, crash or trip a sanitizer.
#include <unistd.h>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "service/event_hub.hpp"
#include "service/http_api.hpp"
#include "service/http_front.hpp"
#include "service/metrics.hpp"
#include "service/scheduler.hpp"
#include "service/service.hpp"
#include "store/sqlite_job_store.hpp"

namespace {

using namespace hbake::service;
using hbake::store::SqliteJobStore;
namespace fs = std::filesystem;

struct Daemon {
  explicit Daemon(const fs::path& d) : dir(d) {
    fs::create_directories(dir / "jobs");
    options.data_dir = dir.string();
    options.max_queue = 40;
    options.max_upload_mb = 4;
    options.max_pixels = 1 << 16;
    config = validate(options);
    store = std::make_unique<SqliteJobStore>((dir / "jobs.sqlite").string());
    scheduler = std::make_unique<Scheduler>(*store, hub, metrics, log, dir, config.max_pixels,
                                            config.lease.max_attempts);
    scheduler->start({"none"});
    // Event streams end after their first event (nothing here would ever end them otherwise).
    hub.shutdown();
    ctx = std::make_unique<ApiContext>(config, *store, hub, *scheduler, metrics, log, draining,
                                       nullptr);
    front = std::make_unique<HttpFront>(FrontLimits{}, 1);
    mount_api(*front, *ctx);
  }
  ~Daemon() {
    hub.shutdown();
    front.reset();
    ctx.reset();
    scheduler.reset();
    store.reset();
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  fs::path dir;
  ServeOptions options;
  ServeConfig config;  // what the API reads: `options`, validated
  EventHub hub;
  Metrics metrics;
  EventLog log{LogFormat::text, LogLevel::error};  // job events would drown the fuzzer's output
  std::atomic<bool> draining{false};
  std::unique_ptr<SqliteJobStore> store;
  std::unique_ptr<Scheduler> scheduler;
  std::unique_ptr<ApiContext> ctx;
  std::unique_ptr<HttpFront> front;
};

std::unique_ptr<Daemon>& daemon() {
  static std::unique_ptr<Daemon> d;
  return d;
}

// Checks every response in `out` (pipelined responses follow each other).
void check(const std::string& out) {
  std::size_t pos = 0;
  while (pos < out.size()) {
    if (out.compare(pos, 9, "HTTP/1.1 ") != 0) std::abort();
    const int status = std::atoi(out.c_str() + pos + 9);
    if (status < 100 || status > 599 || status == 500) std::abort();
    const std::size_t head_end = out.find("\r\n\r\n", pos);
    if (head_end == std::string::npos) std::abort();
    const std::string head = out.substr(pos, head_end - pos);
    pos = head_end + 4;
    if (head.find("Transfer-Encoding: chunked") != std::string::npos) return;  // an event stream
    std::size_t length = 0;
    if (const auto cl = head.find("Content-Length: "); cl != std::string::npos)
      length = std::strtoull(head.c_str() + cl + 16, nullptr, 10);
    // A HEAD answer declares its length and sends no body: the next answer (or nothing) follows.
    if (pos == out.size() || out.compare(pos, 9, "HTTP/1.1 ") == 0) continue;
    if (pos + length > out.size()) std::abort();
    if (head.find("Content-Type: application/json") != std::string::npos &&
        !nlohmann::json::accept(out.substr(pos, length)))
      std::abort();
    pos += length;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static int runs = 0;
  auto& d = daemon();
  // A fresh store now and then, so a full queue (429 before decoding) does not hide the rest.
  if (!d || ++runs % 256 == 0) {
    d.reset();
    const fs::path dir =
        fs::temp_directory_path() / ("hbake-fuzz-http-" + std::to_string(::getpid()));
    d = std::make_unique<Daemon>(dir);
  }
  check(d->front->handle_bytes(std::string_view(reinterpret_cast<const char*>(data), size)));
  return 0;
}
