// One connection of the HTTP front (http_front.hpp): its socket (and TLS session), the bytes read
// and not yet consumed, what it owes its peer, its phase and deadline; and the non-blocking I/O on
// it, plain or TLS.
#pragma once

#include <openssl/ssl.h>
#include <sys/socket.h>
#include <sys/types.h>

#include <atomic>
#include <chrono>
#include <cstddef>
#include <string>

#include "service/front_outbox.hpp"

namespace hbake::service::front {

struct Connection {
  int fd = -1;
  SSL* ssl = nullptr;
  bool handshaken = true;        // false while a TLS handshake is under way
  bool wants_write = false;      // the TLS handshake waits for the socket to be writable
  bool send_wants_read = false;  // sending: TLS waits for the socket to be readable
  std::string buf;               // bytes read and not yet consumed: buf[pos..]
  std::size_t pos = 0;
  std::size_t scanned = 0;  // headers_end's memory
  // body: the gate receives the request's body before a handler runs (front_body.hpp).
  // sending: the gate sends the rest of an answer its handler left in `out`.
  enum class Phase { idle, headers, body, handler, sending } phase = Phase::idle;
  std::size_t body_begin = 0, body_end = 0;  // the body's bytes in buf, once its head is in
  std::size_t reserved = 0;                  // of the gate's body budget
  std::size_t credential = 0;  // counted against this credential's cap while busy; 0: none
  int unsent_when_idle = 0;    // idle: the send queue's unsent bytes at the last deadline
  Outbox out;                  // what the peer is owed
  Clock::time_point body_start;
  Clock::time_point deadline;
  int served = 0;
  bool close_after = false;  // the response said Connection: close, or I/O failed
  std::string remote_ip, local_ip;
  int remote_port = 0, local_port = 0;

  std::size_t buffered() const { return buf.size() - pos; }
  void consume(std::size_t n) {
    pos += n;
    if (pos == buf.size()) {
      buf.clear();
      pos = 0;
      scanned = 0;
    }
  }
};

// Offset just past the CRLF CRLF that ends the request headers in buf[from..], or npos. (Lines
// ending in a bare LF are what cpp-httplib skips: such a request never completes, and times out
// here rather than on a handler thread.) `scanned` remembers how far earlier calls looked, so a
// trickled request costs O(bytes).
std::size_t headers_end(const std::string& buf, std::size_t from, std::size_t& scanned);

// The numeric address and port of `a` (IPv4 or IPv6).
void address_of(const sockaddr_storage& a, std::string& ip, int& port);

// ---- raw I/O: plain or TLS, non-blocking. >0 bytes, 0 EOF, -1 would block, -2 error.
ssize_t raw_read(Connection& c, char* p, std::size_t n);
// Also -3: TLS wants the socket readable first.
ssize_t raw_write(Connection& c, const char* p, std::size_t n);
// Sends what `c` owes its peer (c.out) without blocking.
enum class Sent { all, blocked, wants_read, failed };
Sent send_owed(Connection& c);

// Waits for `events` on c.fd until `until` (in slices, so a shutdown's abort is seen).
bool wait_for(const Connection& c, short events, Clock::time_point until,
              const std::atomic<bool>& abort_io);

}  // namespace hbake::service::front
