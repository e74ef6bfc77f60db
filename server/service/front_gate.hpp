// The HTTP front's event thread, the gate: it owns every connection while nothing is to be done
// on it. It accepts, runs TLS handshakes, reads request headers and then the body a head declares
// without blocking (a slow body costs a socket, never a handler thread), hands a connection whose
// request is in to the handler threads (front_handlers.hpp), takes it back afterwards and sends
// what its answer still owes a slow reader (front_outbox.hpp), and closes connections that miss
// a deadline. It caps connections per address and requests in flight per credential.
#pragma once

#include <openssl/ssl.h>

#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>

#include "service/front_body.hpp"
#include "service/front_connection.hpp"
#include "service/front_shared.hpp"

namespace hbake::service::front {

class Gate {
 public:
  explicit Gate(Shared& shared) : shared_(shared) {}

  // Until the front stops: the listening socket, the connections and the handlers' wake-ups.
  void run();
  // Closes every connection the gate holds.
  void close_all();

  SSL_CTX* tls = nullptr;  // null: plain HTTP
  int listen_fd = -1, epoll_fd = -1;

 private:
  void watch(Connection& c, bool add);
  void close_connection(Connection& c);
  void set_phase(Connection& c, Connection::Phase p);
  void dispatch(Connection& c);
  // A best-effort answer on a connection about to close (never blocks).
  void answer_and_close(Connection& c, const char* status);
  // The same with Retry-After and a JSON error body, as the API's admission answers.
  void answer_busy(Connection& c, int status, const char* reason, const char* code,
                   const std::string& message);
  // Counts c's request against `credential`'s cap on requests in flight (0: none to count);
  // false when the cap is reached. A connection counts once, until it is idle again.
  bool count_credential(Connection& c, std::size_t credential);
  void release_credential(Connection& c);
  // Complete headers buffered: the body received first (start_body), then to a handler.
  // Otherwise keep reading (and start the deadline).
  void advance(Connection& c);
  // A head whose body the gate receives (front_body.hpp): false when its handler is to read it
  // (no declared length, or over the largest body; its handler refuses it). A body the budget
  // cannot take now is answered 503 with Retry-After, unread, and its connection closed.
  bool start_body(Connection& c, const HeadFacts& head, std::size_t head_end);
  // The body's progress: to a handler once it is whole; the deadline moves with the minimum rate.
  void continue_body(Connection& c);
  // Sends what the connection owes (front_outbox.hpp); idle once all of it is out.
  void continue_sending(Connection& c);
  // Waits for its next request (`add`: back in the epoll set from a handler).
  void become_idle(Connection& c, bool add);
  // An idle connection whose peer is still taking the end of the last answer from the socket's
  // send queue (less of it unsent than at the last look): its idle time starts again, so a client
  // reading a large answer slowly finds its connection open for the next request.
  bool still_draining(Connection& c);
  void on_event(Connection& c, std::uint32_t events);
  void accept_all();
  void take_back();
  // Accepts from here on with a reloaded TLS context, if one is waiting; connections made with
  // the old one hold a reference to it (SSL_new), so freeing it here only drops the gate's.
  void adopt_next_tls();
  void expire(Clock::time_point now);

  Shared& shared_;
  // Gate thread only.
  std::unordered_map<int, std::unique_ptr<Connection>> connections_;
  std::size_t body_bytes_ = 0;                   // reserved by the bodies being received
  std::unordered_map<std::string, int> per_ip_;  // open connections by address
  std::unordered_map<std::size_t, int> busy_per_credential_;  // requests in flight
};

}  // namespace hbake::service::front
