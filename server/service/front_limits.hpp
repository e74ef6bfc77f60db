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
  std::chrono::milliseconds write_timeout{30'000};   // without the peer taking a byte
  std::chrono::milliseconds body_grace{5'000};       // before the minimum rate applies
  std::size_t min_body_bytes_per_second = 16 * 1024;
  // Bodies the gate receives before a handler runs: all of them together at most this many
  // bytes (one more is answered 503 with Retry-After, unread); each at most max_body_bytes.
  std::size_t body_budget_bytes = std::size_t{1} << 30;
  std::size_t max_body_bytes = std::size_t{256} << 20;  // larger: refused by its handler, unread
  std::size_t max_header_bytes = 64 * 1024;             // request line and headers together
  int max_connections = 4096;                           // beyond: accepted and closed at once
  int max_requests_per_connection = 1000;
};

// PEM files; both empty: plain HTTP.
struct TlsFiles {
  std::string cert;  // certificate chain
  std::string key;   // private key
};

}  // namespace hbake::service
