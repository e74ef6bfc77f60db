#include "service/http_front.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <openssl/err.h>
#include <openssl/ssl.h>
#include <poll.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>
#include <unordered_map>
#include <vector>

#include "common/error.hpp"

namespace hbake::service {
namespace {

using Clock = std::chrono::steady_clock;

std::string openssl_error() {
  std::string out;
  while (const unsigned long e = ERR_get_error()) {
    char buf[256];
    ERR_error_string_n(e, buf, sizeof buf);
    if (!out.empty()) out += "; ";
    out += buf;
  }
  return out.empty() ? "unknown error" : out;
}

void address_of(const sockaddr_storage& a, std::string& ip, int& port) {
  char buf[INET6_ADDRSTRLEN] = "";
  if (a.ss_family == AF_INET) {
    const auto& v4 = reinterpret_cast<const sockaddr_in&>(a);
    inet_ntop(AF_INET, &v4.sin_addr, buf, sizeof buf);
    port = ntohs(v4.sin_port);
  } else if (a.ss_family == AF_INET6) {
    const auto& v6 = reinterpret_cast<const sockaddr_in6&>(a);
    inet_ntop(AF_INET6, &v6.sin6_addr, buf, sizeof buf);
    port = ntohs(v6.sin6_port);
  }
  ip = buf;
}

// Offset just past the CRLF CRLF that ends the request headers in buf[from..], or npos. (Lines
// ending in a bare LF are what cpp-httplib skips: such a request never completes, and times out
// here rather than on a handler thread.) `scanned` remembers how far earlier calls looked, so a
// trickled request costs O(bytes).
std::size_t headers_end(const std::string& buf, std::size_t from, std::size_t& scanned) {
  std::size_t i = std::max(from + 3, scanned);
  for (; i < buf.size(); ++i)
    if (buf[i] == '\n' && buf[i - 1] == '\r' && buf[i - 2] == '\n' && buf[i - 3] == '\r')
      return i + 1;
  scanned = buf.size();
  return std::string::npos;
}

}  // namespace

bool is_loopback_host(const std::string& host) {
  std::string h = host;
  if (h.size() >= 2 && h.front() == '[' && h.back() == ']') h = h.substr(1, h.size() - 2);
  if (h.empty()) return false;  // every interface
  addrinfo hints{};
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* list = nullptr;
  if (getaddrinfo(h.c_str(), nullptr, &hints, &list) != 0 || !list) return false;
  bool all = true;
  for (const addrinfo* a = list; a; a = a->ai_next) {
    if (a->ai_family == AF_INET) {
      const auto* v4 = reinterpret_cast<const sockaddr_in*>(a->ai_addr);
      all = all && (ntohl(v4->sin_addr.s_addr) >> 24) == 127;
    } else if (a->ai_family == AF_INET6) {
      const auto* v6 = reinterpret_cast<const sockaddr_in6*>(a->ai_addr);
      all = all && IN6_IS_ADDR_LOOPBACK(&v6->sin6_addr);
    } else {
      all = false;
    }
  }
  freeaddrinfo(list);
  return all;
}

struct Connection {
  int fd = -1;
  SSL* ssl = nullptr;
  bool handshaken = true;    // false while a TLS handshake is under way
  bool wants_write = false;  // the TLS handshake waits for the socket to be writable
  std::string buf;           // bytes read and not yet consumed: buf[pos..]
  std::size_t pos = 0;
  std::size_t scanned = 0;  // headers_end's memory
  enum class Phase { idle, headers, handler } phase = Phase::idle;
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

struct HttpFront::Impl {
  Impl(HttpFront& s, FrontLimits l, int n) : self(s), limits(l), handlers(std::max(1, n)) {}

  HttpFront& self;
  FrontLimits limits;
  int handlers;
  SSL_CTX* tls = nullptr;
  int listen_fd = -1, epoll_fd = -1, wake_fd = -1;
  std::atomic<bool> stopping{false};
  std::atomic<bool> abort_io{false};  // in-flight I/O gives up (shutdown grace is over)

  // Gate thread only.
  std::unordered_map<int, std::unique_ptr<Connection>> connections;

  // Gate -> handlers.
  std::mutex work_mutex;
  std::condition_variable work_cv;
  std::deque<Connection*> work;
  // Handlers -> gate.
  std::mutex back_mutex;
  std::vector<Connection*> back;

  std::atomic<int> open{0}, reading{0}, in_handler{0};
  std::atomic<long long> timed_out{0}, refused{0};

  // ---- raw I/O: plain or TLS, non-blocking. >0 bytes, 0 EOF, -1 would block, -2 error.
  ssize_t raw_read(Connection& c, char* p, std::size_t n) {
    if (c.ssl) {
      const int r = SSL_read(c.ssl, p, static_cast<int>(std::min<std::size_t>(n, 1 << 30)));
      if (r > 0) return r;
      const int e = SSL_get_error(c.ssl, r);
      if (e == SSL_ERROR_WANT_READ) return -1;
      if (e == SSL_ERROR_WANT_WRITE) {
        c.wants_write = true;
        return -1;
      }
      if (e == SSL_ERROR_ZERO_RETURN) return 0;
      ERR_clear_error();
      return -2;
    }
    const ssize_t r = ::recv(c.fd, p, n, 0);
    if (r >= 0) return r;
    return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR ? -1 : -2;
  }
  ssize_t raw_write(Connection& c, const char* p, std::size_t n) {
    if (c.ssl) {
      const int r = SSL_write(c.ssl, p, static_cast<int>(std::min<std::size_t>(n, 1 << 30)));
      if (r > 0) return r;
      const int e = SSL_get_error(c.ssl, r);
      if (e == SSL_ERROR_WANT_WRITE) return -1;
      if (e == SSL_ERROR_WANT_READ) {
        c.wants_write = false;
        return -3;  // wait for readable
      }
      ERR_clear_error();
      return -2;
    }
    const ssize_t r = ::send(c.fd, p, n, MSG_NOSIGNAL);
    if (r >= 0) return r;
    return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR ? -1 : -2;
  }
  // Waits for `events` on c.fd until `until` (in slices, so a shutdown's abort is seen).
  bool wait_for(const Connection& c, short events, Clock::time_point until) {
    for (;;) {
      if (abort_io) return false;
      const auto now = Clock::now();
      if (now >= until) return false;
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - now);
      pollfd p{c.fd, events, 0};
      const int r = ::poll(&p, 1, static_cast<int>(std::min<long long>(left.count() + 1, 200)));
      if (r > 0) return true;
      if (r < 0 && errno != EINTR) return false;
    }
  }

  // ---- the handler side
  class ConnStream final : public httplib::Stream {
   public:
    ConnStream(Impl& f, Connection& c) : f_(f), c_(c), start_(Clock::now()) {}

    bool is_readable() const override {
      if (c_.buffered() > 0 || (c_.ssl && SSL_pending(c_.ssl) > 0)) return true;
      pollfd p{c_.fd, POLLIN, 0};
      return ::poll(&p, 1, 0) > 0;
    }
    bool is_writable() const override {
      if (f_.abort_io) return false;
      // A peer that hung up: an event stream ends here rather than at its next write.
      char probe;
      const ssize_t r = ::recv(c_.fd, &probe, 1, MSG_PEEK | MSG_DONTWAIT);
      if (r == 0) return false;
      pollfd p{c_.fd, POLLOUT, 0};
      return ::poll(&p, 1, static_cast<int>(f_.limits.write_timeout.count())) > 0 &&
             !(p.revents & (POLLERR | POLLHUP));
    }
    ssize_t read(char* ptr, std::size_t size) override {
      if (c_.buffered() > 0) {
        const std::size_t n = std::min(size, c_.buffered());
        std::memcpy(ptr, c_.buf.data() + c_.pos, n);
        c_.consume(n);
        return static_cast<ssize_t>(n);
      }
      // The body (or anything past the buffered headers): at the minimum average rate once the
      // grace period is over.
      for (;;) {
        const ssize_t r = f_.raw_read(c_, ptr, size);
        if (r > 0) {
          from_socket_ += static_cast<std::size_t>(r);
          return r;
        }
        if (r == 0 || r == -2) {
          c_.close_after = true;
          return -1;
        }
        const auto allowance = std::chrono::milliseconds(
            f_.limits.min_body_bytes_per_second == 0
                ? 0
                : static_cast<long long>(from_socket_ * 1000 /
                                         f_.limits.min_body_bytes_per_second));
        const auto until = start_ + f_.limits.body_grace + allowance;
        if (!f_.wait_for(c_, c_.wants_write ? POLLOUT : POLLIN, until)) {
          c_.close_after = true;
          f_.timed_out++;
          return -1;
        }
        c_.wants_write = false;
      }
    }
    ssize_t write(const char* ptr, std::size_t size) override {
      std::size_t done = 0;
      while (done < size) {
        const ssize_t r = f_.raw_write(c_, ptr + done, size - done);
        if (r > 0) {
          done += static_cast<std::size_t>(r);
          continue;
        }
        if (r == -2 ||
            !f_.wait_for(c_, r == -3 ? POLLIN : POLLOUT, Clock::now() + f_.limits.write_timeout)) {
          c_.close_after = true;
          return -1;
        }
      }
      return static_cast<ssize_t>(size);
    }
    void get_remote_ip_and_port(std::string& ip, int& port) const override {
      ip = c_.remote_ip;
      port = c_.remote_port;
    }
    void get_local_ip_and_port(std::string& ip, int& port) const override {
      ip = c_.local_ip;
      port = c_.local_port;
    }
    socket_t socket() const override { return c_.fd; }

   private:
    Impl& f_;
    Connection& c_;
    Clock::time_point start_;
    std::size_t from_socket_ = 0;
  };

  // The request whose headers are in c.buf, on this thread. False: close the connection.
  bool run_request(Connection& c) {
    ConnStream stream(*this, c);
    const bool last = stopping || c.served + 1 >= limits.max_requests_per_connection;
    bool closed_by_client = false;
    const bool ok = process(self, stream, c, last, closed_by_client);
    ++c.served;
    return ok && !closed_by_client && !last && !c.close_after;
  }

  static Connection*& current_connection() {
    static thread_local Connection* current = nullptr;
    return current;
  }
  using Cleanups = std::vector<std::function<void()>>;
  static Cleanups*& current_cleanups() {
    static thread_local Cleanups* current = nullptr;
    return current;
  }
  // One request through the library with its request-end callbacks.
  static bool process(HttpFront& self, httplib::Stream& stream, Connection& c, bool last,
                      bool& closed_by_client) {
    Cleanups cleanups;
    current_connection() = &c;
    current_cleanups() = &cleanups;
    bool ok = false;
    try {
      ok = self.process_request(stream, last, closed_by_client, nullptr);
    } catch (...) {
      // The library catches what handlers throw; anything else ends the connection only.
      ok = false;
    }
    current_connection() = nullptr;
    current_cleanups() = nullptr;
    for (auto& f : cleanups) f();
    return ok;
  }

  // On a kept-alive connection the next request often follows within a moment (a client
  // polling status): wait that moment here and serve it on this thread, instead of two hand-offs
  // through the event thread. True when the next request's headers are complete in c.buf.
  static constexpr int kLingerMs = 2;
  bool next_request_soon(Connection& c) {
    if (headers_end(c.buf, c.pos, c.scanned) != std::string::npos) return true;  // pipelined
    if (!c.ssl || SSL_pending(c.ssl) == 0) {
      pollfd p{c.fd, POLLIN, 0};
      if (::poll(&p, 1, kLingerMs) <= 0) return false;
    }
    char chunk[16384];
    for (;;) {
      const ssize_t r = raw_read(c, chunk, sizeof chunk);
      if (r > 0) {
        c.buf.append(chunk, static_cast<std::size_t>(r));
        if (c.buffered() > limits.max_header_bytes) return false;  // the gate answers 431
        continue;
      }
      if (r == 0 || r == -2) {
        c.close_after = true;
        return false;
      }
      break;  // would block
    }
    return !c.wants_write && headers_end(c.buf, c.pos, c.scanned) != std::string::npos;
  }

  void handler_loop() {
    for (;;) {
      Connection* c = nullptr;
      {
        std::unique_lock lock(work_mutex);
        work_cv.wait(lock, [&] { return !work.empty() || stopping; });
        if (work.empty()) return;
        c = work.front();
        work.pop_front();
      }
      in_handler++;
      bool keep = run_request(*c);
      while (keep && !stopping && next_request_soon(*c)) keep = run_request(*c);
      in_handler--;
      c->close_after = c->close_after || !keep;
      {
        std::lock_guard lock(back_mutex);
        back.push_back(c);
      }
      const std::uint64_t one = 1;
      [[maybe_unused]] const auto w = ::write(wake_fd, &one, sizeof one);
    }
  }

  // ---- the gate (event thread)
  void watch(Connection& c, bool add) {
    epoll_event ev{};
    ev.events = EPOLLIN | EPOLLRDHUP | (c.wants_write ? EPOLLOUT : 0u);
    ev.data.fd = c.fd;
    ::epoll_ctl(epoll_fd, add ? EPOLL_CTL_ADD : EPOLL_CTL_MOD, c.fd, &ev);
  }

  void close_connection(Connection& c) {
    if (c.phase == Connection::Phase::headers) reading--;
    ::epoll_ctl(epoll_fd, EPOLL_CTL_DEL, c.fd, nullptr);
    if (c.ssl) {
      if (c.handshaken) SSL_shutdown(c.ssl);  // best effort close_notify, non-blocking
      SSL_free(c.ssl);
    }
    open--;  // before the close: a peer that sees its connection end sees it counted
    ::close(c.fd);
    connections.erase(c.fd);  // destroys c
  }

  void set_phase(Connection& c, Connection::Phase p) {
    if (c.phase == Connection::Phase::headers) reading--;
    if (p == Connection::Phase::headers) reading++;
    c.phase = p;
  }

  void dispatch(Connection& c) {
    ::epoll_ctl(epoll_fd, EPOLL_CTL_DEL, c.fd, nullptr);
    set_phase(c, Connection::Phase::handler);
    {
      std::lock_guard lock(work_mutex);
      work.push_back(&c);
    }
    work_cv.notify_one();
  }

  // A best-effort answer on a connection about to close (never blocks).
  void answer_and_close(Connection& c, const char* status) {
    const std::string msg =
        std::string("HTTP/1.1 ") + status + "\r\nContent-Length: 0\r\nConnection: close\r\n\r\n";
    if (c.handshaken) raw_write(c, msg.data(), msg.size());
    close_connection(c);
  }

  // Complete headers buffered: to a handler. Otherwise keep reading (and start the deadline).
  void advance(Connection& c) {
    if (c.buffered() > 0) {
      if (headers_end(c.buf, c.pos, c.scanned) != std::string::npos) {
        dispatch(c);
        return;
      }
      if (c.buffered() > limits.max_header_bytes) {
        answer_and_close(c, "431 Request Header Fields Too Large");
        return;
      }
      if (c.phase == Connection::Phase::idle) {
        set_phase(c, Connection::Phase::headers);
        c.deadline = Clock::now() + limits.header_timeout;
      }
    }
  }

  void on_event(Connection& c, std::uint32_t events) {
    if (!c.handshaken) {
      const int r = SSL_accept(c.ssl);
      if (r == 1) {
        c.handshaken = true;
        c.wants_write = false;
        watch(c, false);
      } else {
        const int e = SSL_get_error(c.ssl, r);
        if (e == SSL_ERROR_WANT_READ || e == SSL_ERROR_WANT_WRITE) {
          const bool ww = e == SSL_ERROR_WANT_WRITE;
          if (ww != c.wants_write) {
            c.wants_write = ww;
            watch(c, false);
          }
          return;
        }
        ERR_clear_error();
        close_connection(c);
        return;
      }
    }
    char chunk[16384];
    for (;;) {
      const bool had_write_wait = c.wants_write;
      const ssize_t r = raw_read(c, chunk, sizeof chunk);
      if (r > 0) {
        c.buf.append(chunk, static_cast<std::size_t>(r));
        if (c.buffered() > limits.max_header_bytes) break;
        continue;
      }
      if (r == 0 || r == -2) {
        close_connection(c);
        return;
      }
      if (c.wants_write != had_write_wait) watch(c, false);
      break;
    }
    if ((events & (EPOLLHUP | EPOLLERR)) && c.buffered() == 0) {
      close_connection(c);
      return;
    }
    advance(c);
  }

  void accept_all() {
    for (;;) {
      sockaddr_storage peer{};
      socklen_t len = sizeof peer;
      const int fd = ::accept4(listen_fd, reinterpret_cast<sockaddr*>(&peer), &len,
                               SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) {
        if (errno == EINTR || errno == ECONNABORTED) continue;
        return;  // EAGAIN, or out of descriptors: try again on the next event
      }
      if (open >= limits.max_connections) {
        refused++;
        static const char kBusy[] =
            "HTTP/1.1 503 Service Unavailable\r\nRetry-After: 1\r\nContent-Length: 0\r\n"
            "Connection: close\r\n\r\n";
        if (!tls) [[maybe_unused]]
          const auto w = ::send(fd, kBusy, sizeof kBusy - 1, MSG_NOSIGNAL);
        ::close(fd);
        continue;
      }
      const int one = 1;
      ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      auto c = std::make_unique<Connection>();
      c->fd = fd;
      address_of(peer, c->remote_ip, c->remote_port);
      sockaddr_storage local{};
      socklen_t llen = sizeof local;
      if (::getsockname(fd, reinterpret_cast<sockaddr*>(&local), &llen) == 0)
        address_of(local, c->local_ip, c->local_port);
      if (tls) {
        c->ssl = SSL_new(tls);
        if (!c->ssl || SSL_set_fd(c->ssl, fd) != 1) {
          if (c->ssl) SSL_free(c->ssl);
          ::close(fd);
          continue;
        }
        SSL_set_accept_state(c->ssl);
        c->handshaken = false;
        // The handshake counts as header time.
        c->phase = Connection::Phase::headers;
        reading++;
        c->deadline = Clock::now() + limits.header_timeout;
      } else {
        c->deadline = Clock::now() + limits.header_timeout;
      }
      Connection& ref = *c;
      connections.emplace(fd, std::move(c));
      open++;
      watch(ref, true);
    }
  }

  void take_back() {
    std::vector<Connection*> returned;
    {
      std::lock_guard lock(back_mutex);
      returned.swap(back);
    }
    for (Connection* c : returned) {
      set_phase(*c, Connection::Phase::idle);
      if (c->close_after || stopping) {
        close_connection(*c);
        continue;
      }
      c->deadline = Clock::now() + limits.idle_timeout;
      c->wants_write = false;
      watch(*c, true);
      advance(*c);  // a pipelined request may be buffered already
    }
  }

  void expire(Clock::time_point now) {
    std::vector<Connection*> late;
    for (auto& [fd, c] : connections)
      if (c->phase != Connection::Phase::handler && now >= c->deadline) late.push_back(c.get());
    for (Connection* c : late) {
      if (c->phase == Connection::Phase::headers) {
        timed_out++;
        answer_and_close(*c, "408 Request Timeout");
      } else {
        close_connection(*c);  // idle keep-alive: nothing owed
      }
    }
  }
};

HttpFront::HttpFront(FrontLimits limits, int handlers, const TlsFiles& tls)
    : impl_(std::make_unique<Impl>(*this, limits, handlers)) {
  set_keep_alive_max_count(static_cast<std::size_t>(limits.max_requests_per_connection));
  set_keep_alive_timeout(std::max<long long>(
      1, std::chrono::duration_cast<std::chrono::seconds>(limits.idle_timeout).count()));
  // The front answers every socket itself; the library only sees whole requests through
  // process_request. Its logger runs after each response: a handler that asked to close the
  // connection (a refused, unread body) gets it closed.
  set_logger([](const httplib::Request&, const httplib::Response& res) {
    if (Connection* c = Impl::current_connection())
      if (res.get_header_value("Connection") == "close") c->close_after = true;
  });
  if (tls.cert.empty() != tls.key.empty())
    throw Error(ErrorCode::io, "TLS needs both --tls-cert and --tls-key");
  if (!tls.cert.empty()) {
    SSL_CTX* ctx = SSL_CTX_new(TLS_server_method());
    if (!ctx) throw Error(ErrorCode::io, "TLS: " + openssl_error());
    SSL_CTX_set_min_proto_version(ctx, TLS1_2_VERSION);
    SSL_CTX_set_mode(ctx, SSL_MODE_ACCEPT_MOVING_WRITE_BUFFER | SSL_MODE_ENABLE_PARTIAL_WRITE);
    std::string why;
    if (SSL_CTX_use_certificate_chain_file(ctx, tls.cert.c_str()) != 1)
      why = "cannot load certificate '" + tls.cert + "': " + openssl_error();
    else if (SSL_CTX_use_PrivateKey_file(ctx, tls.key.c_str(), SSL_FILETYPE_PEM) != 1)
      why = "cannot load private key '" + tls.key + "': " + openssl_error();
    else if (SSL_CTX_check_private_key(ctx) != 1)
      why = "the key '" + tls.key + "' does not match the certificate '" + tls.cert + "'";
    if (!why.empty()) {
      SSL_CTX_free(ctx);
      throw Error(ErrorCode::io, "TLS: " + why);
    }
    impl_->tls = ctx;
  }
  impl_->wake_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  impl_->epoll_fd = ::epoll_create1(EPOLL_CLOEXEC);
  if (impl_->wake_fd < 0 || impl_->epoll_fd < 0)
    throw Error(ErrorCode::io, std::string("event loop: ") + std::strerror(errno));
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.fd = impl_->wake_fd;
  ::epoll_ctl(impl_->epoll_fd, EPOLL_CTL_ADD, impl_->wake_fd, &ev);
}

HttpFront::~HttpFront() {
  Impl& f = *impl_;
  while (!f.connections.empty()) f.close_connection(*f.connections.begin()->second);
  if (f.listen_fd >= 0) ::close(f.listen_fd);
  if (f.epoll_fd >= 0) ::close(f.epoll_fd);
  if (f.wake_fd >= 0) ::close(f.wake_fd);
  if (f.tls) SSL_CTX_free(f.tls);
}

bool HttpFront::tls() const {
  return impl_->tls != nullptr;
}

int HttpFront::bind(const std::string& host_in, int port) {
  Impl& f = *impl_;
  std::string host = host_in;
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']')
    host = host.substr(1, host.size() - 2);
  // Many idle connections cost a descriptor each, not a thread: allow as many as the hard limit.
  rlimit lim{};
  if (::getrlimit(RLIMIT_NOFILE, &lim) == 0 && lim.rlim_cur < lim.rlim_max) {
    lim.rlim_cur = std::min<rlim_t>(lim.rlim_max, 1 << 16);
    ::setrlimit(RLIMIT_NOFILE, &lim);
  }
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* list = nullptr;
  const std::string service = std::to_string(port);
  if (const int rc =
          getaddrinfo(host.empty() ? nullptr : host.c_str(), service.c_str(), &hints, &list);
      rc != 0)
    throw Error(ErrorCode::io, "cannot resolve '" + host_in + "': " + gai_strerror(rc));
  std::string why = "no address";
  for (const addrinfo* a = list; a && f.listen_fd < 0; a = a->ai_next) {
    const int fd =
        ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    const int one = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (::bind(fd, a->ai_addr, a->ai_addrlen) == 0 && ::listen(fd, 1024) == 0) {
      f.listen_fd = fd;
    } else {
      why = std::strerror(errno);
      ::close(fd);
    }
  }
  freeaddrinfo(list);
  if (f.listen_fd < 0)
    throw Error(ErrorCode::io, "cannot listen on " + host_in + ":" + service + ": " + why);
  sockaddr_storage bound{};
  socklen_t len = sizeof bound;
  ::getsockname(f.listen_fd, reinterpret_cast<sockaddr*>(&bound), &len);
  std::string ip;
  int bound_port = 0;
  address_of(bound, ip, bound_port);
  // The library reads svr_sock_ as "still serving": a chunked response (an event stream) ends
  // when it turns invalid, which serve() does at shutdown.
  svr_sock_ = f.listen_fd;
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.fd = f.listen_fd;
  ::epoll_ctl(f.epoll_fd, EPOLL_CTL_ADD, f.listen_fd, &ev);
  return bound_port;
}

void HttpFront::serve() {
  Impl& f = *impl_;
  std::vector<std::thread> handlers;
  for (int i = 0; i < f.handlers; ++i) handlers.emplace_back([&f] { f.handler_loop(); });
  std::vector<epoll_event> events(256);
  while (!f.stopping) {
    const int n = ::epoll_wait(f.epoll_fd, events.data(), static_cast<int>(events.size()), 200);
    for (int i = 0; i < n && !f.stopping; ++i) {
      const int fd = events[i].data.fd;
      if (fd == f.wake_fd) {
        std::uint64_t count;
        [[maybe_unused]] const auto r = ::read(f.wake_fd, &count, sizeof count);
        f.take_back();
      } else if (fd == f.listen_fd) {
        f.accept_all();
      } else {
        // An event gathered in this batch for a connection closed (or handed to a handler)
        // earlier in it is stale; one for a reused descriptor costs a read that would block.
        const auto it = f.connections.find(fd);
        if (it == f.connections.end() || it->second->phase == Connection::Phase::handler) continue;
        f.on_event(*it->second, events[i].events);
      }
    }
    f.take_back();
    f.expire(Clock::now());
  }
  // Shutdown: no new connections; idle ones close now; requests in flight get a grace period
  // (event streams end at once).
  svr_sock_ = INVALID_SOCKET;
  ::epoll_ctl(f.epoll_fd, EPOLL_CTL_DEL, f.listen_fd, nullptr);
  ::close(f.listen_fd);
  f.listen_fd = -1;
  {
    std::lock_guard lock(f.work_mutex);
    f.work.clear();  // dispatched, not yet started: closed below with the rest
  }
  f.work_cv.notify_all();
  const auto grace_end = Clock::now() + std::chrono::seconds(5);
  while (f.in_handler > 0 && Clock::now() < grace_end)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  f.abort_io = true;
  for (auto& t : handlers) t.join();
  {
    std::lock_guard lock(f.back_mutex);
    f.back.clear();
  }
  while (!f.connections.empty()) f.close_connection(*f.connections.begin()->second);
}

void HttpFront::shutdown() {
  impl_->stopping = true;
  impl_->work_cv.notify_all();
  const std::uint64_t one = 1;
  if (impl_->wake_fd >= 0) [[maybe_unused]]
    const auto w = ::write(impl_->wake_fd, &one, sizeof one);
}

void HttpFront::at_request_end(std::function<void()> f) {
  if (Impl::Cleanups* c = Impl::current_cleanups())
    c->push_back(std::move(f));
  else
    f();
}

HttpFront::Stats HttpFront::stats() const {
  return {impl_->open, impl_->reading, impl_->in_handler, impl_->timed_out, impl_->refused};
}

namespace {

// One connection's bytes from memory, its answer into memory.
class MemoryStream final : public httplib::Stream {
 public:
  explicit MemoryStream(std::string_view in) : in_(in) {}
  bool is_readable() const override { return pos_ < in_.size(); }
  bool is_writable() const override { return true; }
  ssize_t read(char* ptr, std::size_t size) override {
    const std::size_t n = std::min(size, in_.size() - pos_);
    if (n == 0) return -1;
    std::memcpy(ptr, in_.data() + pos_, n);
    pos_ += n;
    return static_cast<ssize_t>(n);
  }
  ssize_t write(const char* ptr, std::size_t size) override {
    out.append(ptr, size);
    return static_cast<ssize_t>(size);
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = "127.0.0.1";
    port = 40000;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip = "127.0.0.1";
    port = 8080;
  }
  socket_t socket() const override { return -1; }
  bool exhausted() const { return pos_ >= in_.size(); }

  std::string out;

 private:
  std::string_view in_;
  std::size_t pos_ = 0;
};

}  // namespace

std::string HttpFront::handle_bytes(std::string_view bytes) {
  MemoryStream stream(bytes);
  Connection c;  // its close request (the logger's) ends the loop
  // "Serving" for the library (see bind) while the bytes run through, if no socket is bound.
  const bool unbound = svr_sock_ == INVALID_SOCKET;
  if (unbound) svr_sock_ = impl_->wake_fd;
  for (int i = 0; i < impl_->limits.max_requests_per_connection && !stream.exhausted(); ++i) {
    bool closed = false;
    if (!Impl::process(*this, stream, c, false, closed) || closed || c.close_after) break;
  }
  if (unbound) svr_sock_ = INVALID_SOCKET;
  return std::move(stream.out);
}

}  // namespace hbake::service
