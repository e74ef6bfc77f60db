// What the HTTP front (http_front.hpp) allows a connection: its deadlines, its sizes, how many at
// once; and the TLS files it serves with.
#pragma once

#include <chrono>
#include <cstddef>
#include <string>

namespace hbake::service {

struct FrontLimits {
  std::chrono::milliseconds header_timeout{10'000};  // first byte to the end of the headers
  std::chrono::milliseconds idle_timeout{5'000};     // keep-alive wait for the next request
  std::chrono::milliseconds body_grace{5'000};       // before the minimum rate applies
  std::size_t min_body_bytes_per_second = 16 * 1024;
  // An answer the peer reads slower than this (on average, after the grace from when it began
  // to be owed) is cut off; 0: no minimum.
  std::chrono::milliseconds send_grace{5'000};
  std::size_t min_send_bytes_per_second = 16 * 1024;
  // An answer's bytes a handler thread leaves to the gate when the peer reads slowly; beyond
  // them the handler waits (at the minimum send rate). Files a route hands to the front
  // (HttpFront::send_file) are not held in memory: the gate reads them a piece at a time.
  std::size_t handler_send_buffer = 256 * 1024;
  // Bodies the gate receives before a handler runs: all of them together at most this many
  // bytes (one more is answered 503 with Retry-After, unread); each at most max_body_bytes.
  std::size_t body_budget_bytes = std::size_t{1} << 30;
  std::size_t max_body_bytes = std::size_t{256} << 20;  // larger: refused by its handler, unread
  std::size_t max_header_bytes = 64 * 1024;             // request line and headers together
  int max_connections = 4096;                           // beyond: accepted and closed at once
  // From one address: beyond, accepted and answered 503 at once (0: no cap). Behind a proxy or
  // load balancer every connection has its address: raise it or set 0 there.
  int max_connections_per_ip = 512;
  // Requests of one credential (Authorization value) in flight at once: bodies being received,
  // requests in a handler, answers being sent. Beyond: 429 with Retry-After (0: no cap).
  int max_requests_per_credential = 64;
  int max_requests_per_connection = 1000;
};

// PEM files; both empty: plain HTTP.
struct TlsFiles {
  std::string cert;  // certificate chain
  std::string key;   // private key
};

}  // namespace hbake::service
