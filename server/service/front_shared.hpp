// What the HTTP front's event thread (front_gate.hpp) and its handler threads
// (front_handlers.hpp) share: the limits, the stop flags, the counters, and the two hand-offs of
// a connection, gate -> handlers when its request headers are complete and back afterwards.
#pragma once

#include <openssl/ssl.h>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <vector>

#include "service/front_connection.hpp"
#include "service/front_limits.hpp"

namespace hbake::service::front {

struct Shared {
  explicit Shared(FrontLimits l) : limits(l) {}

  FrontLimits limits;
  int wake_fd = -1;  // an eventfd: a handler wakes the gate when it hands a connection back
  std::atomic<bool> stopping{false};
  std::atomic<bool> abort_io{false};  // in-flight I/O gives up (shutdown grace is over)

  // Gate -> handlers.
  std::mutex work_mutex;
  std::condition_variable work_cv;
  std::deque<Connection*> work;
  // Handlers -> gate.
  std::mutex back_mutex;
  std::vector<Connection*> back;

  // A reloaded TLS context for the gate to adopt (HttpFront::reload_tls); null: none waiting.
  std::mutex tls_mutex;
  SSL_CTX* next_tls = nullptr;
  std::atomic<int> open{0}, reading{0}, in_handler{0}, sending{0};
  std::atomic<long long> timed_out{0}, refused{0}, over_ip{0}, over_credential{0};
};

}  // namespace hbake::service::front
