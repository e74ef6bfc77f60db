#include "service/http_front.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <thread>
#include <vector>

#include "common/error.hpp"
#include "service/front_connection.hpp"
#include "service/front_gate.hpp"
#include "service/front_handlers.hpp"
#include "service/front_request.hpp"
#include "service/front_shared.hpp"
#include "service/front_tls.hpp"

namespace hbake::service {

using front::Clock;
using front::Connection;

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

// The front's parts: what they share, the library's request runner, the event thread and the
// handler threads.
struct HttpFront::Impl {
  Impl(HttpFront& s, FrontLimits l, int n)
      : shared(l),
        process_request([&s](httplib::Stream& stream, bool last, bool& closed_by_client) {
          return s.process_request(stream, last, closed_by_client, nullptr);
        }),
        gate(shared),
        handlers(shared, process_request),
        handler_threads(std::max(1, n)) {}

  front::Shared shared;
  front::ProcessRequest process_request;
  front::Gate gate;
  front::Handlers handlers;
  int handler_threads;
  TlsFiles tls_files;  // what reload_tls loads again
  bool tls = false;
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
    if (Connection* c = front::current_connection())
      if (res.get_header_value("Connection") == "close") c->close_after = true;
  });
  impl_->gate.tls = front::load_tls_context(tls);
  impl_->tls_files = tls;
  impl_->tls = impl_->gate.tls != nullptr;
  impl_->shared.wake_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  impl_->gate.epoll_fd = ::epoll_create1(EPOLL_CLOEXEC);
  if (impl_->shared.wake_fd < 0 || impl_->gate.epoll_fd < 0)
    throw Error(ErrorCode::io, std::string("event loop: ") + std::strerror(errno));
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.fd = impl_->shared.wake_fd;
  ::epoll_ctl(impl_->gate.epoll_fd, EPOLL_CTL_ADD, impl_->shared.wake_fd, &ev);
}

HttpFront::~HttpFront() {
  Impl& f = *impl_;
  f.gate.close_all();
  if (f.gate.listen_fd >= 0) ::close(f.gate.listen_fd);
  if (f.gate.epoll_fd >= 0) ::close(f.gate.epoll_fd);
  if (f.shared.wake_fd >= 0) ::close(f.shared.wake_fd);
  if (f.gate.tls) SSL_CTX_free(f.gate.tls);
  if (f.shared.next_tls) SSL_CTX_free(f.shared.next_tls);
}

bool HttpFront::tls() const {
  return impl_->tls;
}

void HttpFront::reload_tls() {
  Impl& f = *impl_;
  if (!f.tls)
    throw Error(ErrorCode::invalid_option, "plain HTTP: no certificate to reload", "--tls-cert");
  SSL_CTX* next = front::load_tls_context(f.tls_files);
  {
    std::lock_guard lock(f.shared.tls_mutex);
    if (f.shared.next_tls) SSL_CTX_free(f.shared.next_tls);
    f.shared.next_tls = next;
  }
  const std::uint64_t one = 1;
  [[maybe_unused]] const auto w = ::write(f.shared.wake_fd, &one, sizeof one);
}

int HttpFront::bind(const std::string& host_in, int port) {
  front::Gate& f = impl_->gate;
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
  front::address_of(bound, ip, bound_port);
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
  for (int i = 0; i < f.handler_threads; ++i) handlers.emplace_back([&f] { f.handlers.loop(); });
  f.gate.run();
  // Shutdown: no new connections; idle ones close now; requests in flight get a grace period
  // (event streams end at once).
  svr_sock_ = INVALID_SOCKET;
  ::epoll_ctl(f.gate.epoll_fd, EPOLL_CTL_DEL, f.gate.listen_fd, nullptr);
  ::close(f.gate.listen_fd);
  f.gate.listen_fd = -1;
  {
    std::lock_guard lock(f.shared.work_mutex);
    f.shared.work.clear();  // dispatched, not yet started: closed below with the rest
  }
  f.shared.work_cv.notify_all();
  const auto grace_end = Clock::now() + std::chrono::seconds(5);
  while (f.shared.in_handler > 0 && Clock::now() < grace_end)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  f.shared.abort_io = true;
  for (auto& t : handlers) t.join();
  {
    std::lock_guard lock(f.shared.back_mutex);
    f.shared.back.clear();
  }
  f.gate.close_all();
}

void HttpFront::shutdown() {
  impl_->shared.stopping = true;
  impl_->shared.work_cv.notify_all();
  const std::uint64_t one = 1;
  if (impl_->shared.wake_fd >= 0) [[maybe_unused]]
    const auto w = ::write(impl_->shared.wake_fd, &one, sizeof one);
}

std::optional<std::string> HttpFront::request_range() {
  const front::TakenFields* taken = front::current_taken();
  return taken ? taken->range : std::nullopt;
}

bool HttpFront::send_file(const httplib::Request& req, const std::filesystem::path& path,
                          std::uint64_t first, std::uint64_t length) {
  Connection* c = front::current_connection();
  if (!c || c->fd < 0 || req.method != "GET") return false;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  struct stat st {};
  if (::fstat(fd, &st) != 0 || static_cast<std::uint64_t>(st.st_size) < first + length) {
    ::close(fd);
    return false;
  }
  return c->out.owe_file(fd, first, length);
}

void HttpFront::at_request_end(std::function<void()> f) {
  if (front::Cleanups* c = front::current_cleanups())
    c->push_back(std::move(f));
  else
    f();
}

HttpFront::Stats HttpFront::stats() const {
  const front::Shared& s = impl_->shared;
  return {s.open,      s.reading, s.in_handler, s.sending,
          s.timed_out, s.refused, s.over_ip,    s.over_credential};
}

namespace {

// One connection's bytes from memory, its answer into memory.
class MemoryStream final : public httplib::Stream {
 public:
  explicit MemoryStream(std::string_view in) : in_(in) {}
  // The input, read up to pos(): the head's check (front_head.hpp) edits the unread part, as it
  // edits a connection's buffer.
  std::string& input() { return in_; }
  std::size_t pos() const { return pos_; }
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
  std::string in_;
  std::size_t pos_ = 0;
};

}  // namespace

std::string HttpFront::handle_bytes(std::string_view bytes) {
  MemoryStream stream(bytes);
  Connection c;  // its close request (the logger's) ends the loop
  // "Serving" for the library (see bind) while the bytes run through, if no socket is bound.
  const bool unbound = svr_sock_ == INVALID_SOCKET;
  if (unbound) svr_sock_ = impl_->shared.wake_fd;
  for (int i = 0; i < impl_->shared.limits.max_requests_per_connection && !stream.exhausted();
       ++i) {
    bool closed = false;
    if (!front::check_and_process(impl_->process_request, stream, c, false, closed, stream.input(),
                                  stream.pos()) ||
        closed || c.close_after)
      break;
  }
  if (unbound) svr_sock_ = INVALID_SOCKET;
  return std::move(stream.out);
}

}  // namespace hbake::service
