// The daemon's HTTP front: who holds a thread, and for how long.
//
// cpp-httplib 0.11 gives every connection a pool thread from accept to close, so 40 clients
// trickling header bytes starve the pool and nothing answers, /livez included (issue 10). Here
// one event thread owns every socket while nothing is to be done: it accepts, runs TLS
// handshakes, reads request headers without blocking and closes connections that miss a
// deadline (headers within `header_timeout`, an idle keep-alive connection after
// `idle_timeout`). Only a connection whose request headers are complete goes to a handler thread,
// which runs cpp-httplib's request parser, router and response writer on it (Server's protected
// process_request) and hands the connection back afterwards. A body is read on the handler
// thread at a minimum average rate after a grace period, so a large Content-Length with a short
// body is cut off instead of holding the thread. Sockets are TCP_NODELAY: headers and body go as
// two writes and must not wait for the peer's delayed ACK.
//
// Before the library parses a request, the front checks its head (front_head.hpp): a head
// RFC 9112 says to refuse (whitespace before a colon, control bytes, bare CR or LF, two
// Content-Lengths) is answered 400 here; Range and Accept-Encoding are taken out (the file routes
// answer ranges themselves; no response is compressed).
//
// Routes are mounted on the front as on any httplib::Server (mount_api).
//
// Its parts (front_*.hpp): the limits, a connection and its non-blocking I/O, the event thread
// (the gate), the handler threads, the stream a request is read from and answered on, and the
// run of one request through the library.
#pragma once

#include <httplib.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "service/front_limits.hpp"

namespace hbake::service {

class HttpFront : public httplib::Server {
 public:
  // `handlers`: request threads (each runs one request at a time, an event stream included).
  // Throws Error(io) when the TLS files cannot be loaded.
  HttpFront(FrontLimits limits, int handlers, const TlsFiles& tls = {});
  ~HttpFront() override;
  HttpFront(const HttpFront&) = delete;
  HttpFront& operator=(const HttpFront&) = delete;

  // Binds host:port (port 0: a free one) and listens; returns the bound port. Throws Error(io).
  int bind(const std::string& host, int port);
  // Serves until shutdown(). In-flight requests finish; after a grace period their I/O fails.
  void serve();
  // Any thread, any time (also before serve()).
  void shutdown();
  bool tls() const;
  // Loads the certificate chain and key again from their files (a renewed certificate, on
  // SIGHUP): connections accepted from then on present them; open connections keep theirs.
  // Any thread. Throws Error(io) when the files cannot be loaded or do not match (the current
  // ones stay in use), Error(invalid_option) on plain HTTP.
  void reload_tls();

  // Runs `f` once the request this thread is serving is over, whatever became of it (answered,
  // refused, its body cut off). Outside a request, at once. For what a pre-routing check
  // reserves (upload bytes in flight).
  static void at_request_end(std::function<void()> f);

  // The Range field of the request this thread is serving, if it sent one. The front takes it
  // out of the head before the library parses it (front_head.hpp): the library never answers a
  // range itself, the routes that serve files do (byte_ranges.hpp). Outside a request: nullopt.
  static std::optional<std::string> request_range();

  // Leaves bytes [first, first + length) of the file at `path` for the front to send after the
  // head of the answer to `req` (the request this thread serves): at the peer's pace, a piece at
  // a time, without this thread (front_outbox.hpp). The route then sets Content-Length and no
  // body, and calls this last (nothing it does after may fail). False when `req` is not a GET,
  // is not on a socket (handle_bytes), or the file cannot be opened or is shorter: the route
  // sends the bytes itself.
  static bool send_file(const httplib::Request& req, const std::filesystem::path& path,
                        std::uint64_t first, std::uint64_t length);

  // `bytes` as one connection's input through the router, in this thread; returns every byte the
  // server wrote back. For the fuzzer and tests: the same parser and routes as the socket path.
  std::string handle_bytes(std::string_view bytes);

  struct Stats {
    int open = 0;             // connections the front holds
    int reading_headers = 0;  // a request begun, headers incomplete
    int in_handler = 0;       // with a handler thread now
    int sending = 0;          // the gate sending the rest of an answer to a slow reader
    long long timed_out = 0;  // closed for missing a deadline or the minimum rate, since start
    long long refused = 0;    // over max_connections, since start
    long long over_ip = 0;    // over max_connections_per_ip, since start
    long long over_credential = 0;  // 429 over max_requests_per_credential, since start
  };
  Stats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// True when every address `host` names is a loopback address (127.0.0.0/8, ::1, "localhost").
bool is_loopback_host(const std::string& host);

}  // namespace hbake::service
