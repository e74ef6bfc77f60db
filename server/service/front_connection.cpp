#include "service/front_connection.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <openssl/err.h>
#include <poll.h>

#include <algorithm>
#include <cerrno>

namespace hbake::service::front {

std::size_t headers_end(const std::string& buf, std::size_t from, std::size_t& scanned) {
  std::size_t i = std::max(from + 3, scanned);
  for (; i < buf.size(); ++i)
    if (buf[i] == '\n' && buf[i - 1] == '\r' && buf[i - 2] == '\n' && buf[i - 3] == '\r')
      return i + 1;
  scanned = buf.size();
  return std::string::npos;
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

Sent send_owed(Connection& c) {
  for (;;) {
    const std::string_view next = c.out.next();
    if (next.empty()) return c.out.failed() ? Sent::failed : Sent::all;
    const ssize_t r = raw_write(c, next.data(), next.size());
    if (r > 0) {
      c.out.sent(static_cast<std::size_t>(r));
      continue;
    }
    if (r == -1) return Sent::blocked;
    if (r == -3) return Sent::wants_read;
    return Sent::failed;
  }
}

bool wait_for(const Connection& c, short events, Clock::time_point until,
              const std::atomic<bool>& abort_io) {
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

}  // namespace hbake::service::front
