// hbaked serve: the daemon. Owns the job store, the event hub, the scheduler and the HTTP
// server; the only HTTP code on the server side lives in this folder.
#pragma once

#include <memory>

#include "service/serve_config.hpp"
#include "service/serve_options.hpp"

namespace hbake::service {

class Service {
 public:
  // Validates the options (serve_config.hpp): throws Error(invalid_option) naming the flag at
  // fault, before anything is created or opened.
  explicit Service(const ServeOptions& options);
  ~Service();

  // Locks the data dir (DATA/hbaked.lock: a second daemon on it fails, naming the holder's pid),
  // opens the store (refusing a damaged one, or a missing or empty one beside job folders, see
  // data_dir.hpp; re-queueing jobs a crash left running), starts the workers and binds the
  // socket. Throws Error on failure. After it returns, port() is the bound port.
  // `handle_signals`: SIGTERM/SIGINT drain the daemon; they are blocked here, before any thread
  // starts, so every thread inherits the mask and only run()'s signal thread receives them.
  void start(bool handle_signals);
  int port() const;
  // Serves until stop() (another thread) or, with handle_signals, SIGTERM/SIGINT.
  void run();
  // Drain: refuse new jobs (503 + Retry-After), let running jobs finish within the grace
  // period, re-queue the rest, stop serving.
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hbake::service
