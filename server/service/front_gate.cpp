#include "service/front_gate.hpp"

#include <linux/sockios.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <openssl/err.h>
#include <sys/epoll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <limits>
#include <string>
#include <vector>

#include "service/front_body.hpp"

namespace hbake::service::front {

void Gate::watch(Connection& c, bool add) {
  epoll_event ev{};
  // Sending: only whether the peer takes bytes (a half-closed peer's EPOLLRDHUP would fire on
  // every wait); the next request's bytes wait in the socket until the answer is out.
  if (c.phase == Connection::Phase::sending)
    ev.events = c.send_wants_read ? EPOLLIN : EPOLLOUT;
  else
    ev.events = EPOLLIN | EPOLLRDHUP | (c.wants_write ? EPOLLOUT : 0u);
  ev.data.fd = c.fd;
  ::epoll_ctl(epoll_fd, add ? EPOLL_CTL_ADD : EPOLL_CTL_MOD, c.fd, &ev);
}

void Gate::close_connection(Connection& c) {
  if (c.phase == Connection::Phase::headers) shared_.reading--;
  if (c.phase == Connection::Phase::sending) shared_.sending--;
  body_bytes_ -= c.reserved;
  release_credential(c);
  if (const auto it = per_ip_.find(c.remote_ip); it != per_ip_.end() && --it->second <= 0)
    per_ip_.erase(it);
  ::epoll_ctl(epoll_fd, EPOLL_CTL_DEL, c.fd, nullptr);
  if (c.ssl) {
    if (c.handshaken) SSL_shutdown(c.ssl);  // best effort close_notify, non-blocking
    SSL_free(c.ssl);
  }
  shared_.open--;  // before the close: a peer that sees its connection end sees it counted
  ::close(c.fd);
  connections_.erase(c.fd);  // destroys c
}

void Gate::close_all() {
  while (!connections_.empty()) close_connection(*connections_.begin()->second);
}

void Gate::set_phase(Connection& c, Connection::Phase p) {
  if (c.phase == Connection::Phase::headers) shared_.reading--;
  if (c.phase == Connection::Phase::sending) shared_.sending--;
  if (p == Connection::Phase::headers) shared_.reading++;
  if (p == Connection::Phase::sending) shared_.sending++;
  c.phase = p;
}

bool Gate::count_credential(Connection& c, std::size_t credential) {
  const int cap = shared_.limits.max_requests_per_credential;
  if (credential == 0 || c.credential == credential) return true;
  release_credential(c);
  int& busy = busy_per_credential_[credential];
  if (cap > 0 && busy >= cap) {
    if (busy == 0) busy_per_credential_.erase(credential);
    return false;
  }
  ++busy;
  c.credential = credential;
  return true;
}

void Gate::release_credential(Connection& c) {
  if (c.credential == 0) return;
  if (const auto it = busy_per_credential_.find(c.credential);
      it != busy_per_credential_.end() && --it->second <= 0)
    busy_per_credential_.erase(it);
  c.credential = 0;
}

void Gate::dispatch(Connection& c) {
  ::epoll_ctl(epoll_fd, EPOLL_CTL_DEL, c.fd, nullptr);
  set_phase(c, Connection::Phase::handler);
  {
    std::lock_guard lock(shared_.work_mutex);
    shared_.work.push_back(&c);
  }
  shared_.work_cv.notify_one();
}

void Gate::answer_and_close(Connection& c, const char* status) {
  const std::string msg =
      std::string("HTTP/1.1 ") + status + "\r\nContent-Length: 0\r\nConnection: close\r\n\r\n";
  if (c.handshaken) raw_write(c, msg.data(), msg.size());
  close_connection(c);
}

void Gate::advance(Connection& c) {
  if (c.phase == Connection::Phase::body) {
    continue_body(c);
    return;
  }
  if (c.buffered() > 0) {
    if (const std::size_t end = headers_end(c.buf, c.pos, c.scanned); end != std::string::npos) {
      const HeadFacts head = scan_head_facts(c.buf, c.pos, end);
      if (!count_credential(c, head.credential)) {
        shared_.over_credential++;
        answer_busy(c, 429, "Too Many Requests", "too_many_requests",
                    "this credential has " +
                        std::to_string(shared_.limits.max_requests_per_credential) +
                        " requests in flight already; retry shortly");
        return;
      }
      if (!start_body(c, head, end)) dispatch(c);
      return;
    }
    if (c.buffered() > shared_.limits.max_header_bytes) {
      answer_and_close(c, "431 Request Header Fields Too Large");
      return;
    }
    if (c.phase == Connection::Phase::idle) {
      set_phase(c, Connection::Phase::headers);
      c.deadline = Clock::now() + shared_.limits.header_timeout;
    }
  }
}

void Gate::answer_busy(Connection& c, int status, const char* reason, const char* code,
                       const std::string& message) {
  // As the API's admission answers it: the client retries shortly (nothing of it was read).
  const std::string why = "{\"error\": {\"code\": \"" + std::string(code) + "\", \"message\": \"" +
                          message + "\", \"field\": null}}";
  const std::string answer = "HTTP/1.1 " + std::to_string(status) + " " + reason +
                             "\r\nRetry-After: 2\r\nContent-Type: application/json"
                             "\r\nContent-Length: " +
                             std::to_string(why.size()) + "\r\nConnection: close\r\n\r\n" + why;
  if (c.handshaken) [[maybe_unused]]
    const auto w = raw_write(c, answer.data(), answer.size());
  close_connection(c);
}

bool Gate::start_body(Connection& c, const HeadFacts& body, std::size_t head_end) {
  const FrontLimits& l = shared_.limits;
  if (!body.length || *body.length == 0 || *body.length > l.max_body_bytes) return false;
  if (body_bytes_ + *body.length > l.body_budget_bytes) {
    answer_busy(c, 503, "Service Unavailable", "busy",
                "request bodies of " + std::to_string(l.body_budget_bytes >> 20) +
                    " MiB are being received already; retry shortly");
    return true;
  }
  if (body.expect_size > 0) {  // answered here, not by the library: the body is awaited now
    c.buf.erase(body.expect_begin, body.expect_size);
    head_end -= body.expect_size;
    c.scanned = 0;
    static const char kContinue[] = "HTTP/1.1 100 Continue\r\n\r\n";
    [[maybe_unused]] const auto w = raw_write(c, kContinue, sizeof kContinue - 1);
  }
  set_phase(c, Connection::Phase::body);
  c.body_begin = head_end;
  c.body_end = head_end + *body.length;
  c.reserved = *body.length;
  body_bytes_ += c.reserved;
  c.buf.reserve(c.body_end);  // one allocation for the body, not a doubling per read
  c.body_start = Clock::now();
  continue_body(c);
  return true;
}

void Gate::continue_body(Connection& c) {
  if (c.buf.size() >= c.body_end) {
    body_bytes_ -= c.reserved;
    c.reserved = 0;
    dispatch(c);
    return;
  }
  // At the minimum average rate once the grace period is over, as a handler reads a body.
  const FrontLimits& l = shared_.limits;
  const std::size_t got = c.buf.size() - c.body_begin;
  c.deadline = c.body_start + l.body_grace +
               (l.min_body_bytes_per_second == 0
                    ? std::chrono::milliseconds(std::chrono::hours(24))
                    : std::chrono::milliseconds(got * 1000 / l.min_body_bytes_per_second));
}

void Gate::continue_sending(Connection& c) {
  const Sent s = send_owed(c);
  if (s == Sent::failed) {
    close_connection(c);
    return;
  }
  if (s == Sent::all) {
    if (c.close_after || shared_.stopping)
      close_connection(c);
    else
      become_idle(c, false);
    return;
  }
  const bool wants_read = s == Sent::wants_read;
  if (wants_read != c.send_wants_read) {
    c.send_wants_read = wants_read;
    watch(c, false);
  }
  c.deadline = c.out.deadline(shared_.limits);
}

bool Gate::still_draining(Connection& c) {
  int unsent = 0;  // bytes in the socket's send queue the peer has not acknowledged
  if (::ioctl(c.fd, SIOCOUTQ, &unsent) != 0 || unsent <= 0 || unsent >= c.unsent_when_idle)
    return false;
  c.unsent_when_idle = unsent;
  return true;
}

void Gate::become_idle(Connection& c, bool add) {
  c.unsent_when_idle = std::numeric_limits<int>::max();
  release_credential(c);
  set_phase(c, Connection::Phase::idle);
  c.deadline = Clock::now() + shared_.limits.idle_timeout;
  c.wants_write = false;
  c.send_wants_read = false;
  watch(c, add);
  advance(c);  // a pipelined request may be buffered already
}

void Gate::on_event(Connection& c, std::uint32_t events) {
  if (c.phase == Connection::Phase::sending) {
    continue_sending(c);
    return;
  }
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
      if (c.phase == Connection::Phase::body
              ? c.buf.size() >= c.body_end + shared_.limits.max_header_bytes
              : c.buffered() > shared_.limits.max_header_bytes)
        break;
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

void Gate::accept_all() {
  for (;;) {
    sockaddr_storage peer{};
    socklen_t len = sizeof peer;
    const int fd = ::accept4(listen_fd, reinterpret_cast<sockaddr*>(&peer), &len,
                             SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno == EINTR || errno == ECONNABORTED) continue;
      return;  // EAGAIN, or out of descriptors: try again on the next event
    }
    std::string ip;
    int port = 0;
    address_of(peer, ip, port);
    const int per_ip_cap = shared_.limits.max_connections_per_ip;
    const bool over_ip = per_ip_cap > 0 && per_ip_.count(ip) && per_ip_[ip] >= per_ip_cap;
    if (shared_.open >= shared_.limits.max_connections || over_ip) {
      (over_ip ? shared_.over_ip : shared_.refused)++;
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
    c->remote_ip = ip;
    c->remote_port = port;
    per_ip_[ip]++;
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
      shared_.reading++;
      c->deadline = Clock::now() + shared_.limits.header_timeout;
    } else {
      c->deadline = Clock::now() + shared_.limits.header_timeout;
    }
    Connection& ref = *c;
    connections_.emplace(fd, std::move(c));
    shared_.open++;
    watch(ref, true);
  }
}

void Gate::take_back() {
  std::vector<Connection*> returned;
  {
    std::lock_guard lock(shared_.back_mutex);
    returned.swap(shared_.back);
  }
  for (Connection* c : returned) {
    if ((c->close_after && c->out.empty()) || shared_.stopping) {
      close_connection(*c);
      continue;
    }
    c->wants_write = false;
    c->send_wants_read = false;
    if (c->out.empty()) {
      become_idle(*c, true);
      continue;
    }
    set_phase(*c, Connection::Phase::sending);  // the rest of its answer, at the peer's pace
    c->deadline = c->out.deadline(shared_.limits);
    watch(*c, true);
  }
}

void Gate::expire(Clock::time_point now) {
  std::vector<Connection*> late;
  for (auto& [fd, c] : connections_)
    if (c->phase != Connection::Phase::handler && now >= c->deadline) late.push_back(c.get());
  for (Connection* c : late) {
    if (c->phase == Connection::Phase::headers || c->phase == Connection::Phase::body) {
      shared_.timed_out++;
      answer_and_close(*c, "408 Request Timeout");
    } else if (c->phase == Connection::Phase::sending) {
      shared_.timed_out++;  // slower than the minimum send rate: nothing more can be said
      close_connection(*c);
    } else if (still_draining(*c)) {
      c->deadline = now + shared_.limits.idle_timeout;
    } else {
      close_connection(*c);  // idle keep-alive: nothing owed
    }
  }
}

void Gate::run() {
  std::vector<epoll_event> events(256);
  while (!shared_.stopping) {
    const int n = ::epoll_wait(epoll_fd, events.data(), static_cast<int>(events.size()), 200);
    for (int i = 0; i < n && !shared_.stopping; ++i) {
      const int fd = events[i].data.fd;
      if (fd == shared_.wake_fd) {
        std::uint64_t count;
        [[maybe_unused]] const auto r = ::read(shared_.wake_fd, &count, sizeof count);
        take_back();
      } else if (fd == listen_fd) {
        accept_all();
      } else {
        // An event gathered in this batch for a connection closed (or handed to a handler)
        // earlier in it is stale; one for a reused descriptor costs a read that would block.
        const auto it = connections_.find(fd);
        if (it == connections_.end() || it->second->phase == Connection::Phase::handler) continue;
        on_event(*it->second, events[i].events);
      }
    }
    take_back();
    adopt_next_tls();
    expire(Clock::now());
  }
}

void Gate::adopt_next_tls() {
  SSL_CTX* next = nullptr;
  {
    std::lock_guard lock(shared_.tls_mutex);
    std::swap(next, shared_.next_tls);
  }
  if (!next) return;
  SSL_CTX_free(tls);
  tls = next;
}

}  // namespace hbake::service::front
