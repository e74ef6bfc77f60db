// Raw bytes to a daemon on loopback and its answer back, for requests an HTTP client library
// would not send (bad heads, odd methods) and answers it would hide (headers as sent).
#pragma once

#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <string>

namespace hbake::test {

struct Answer {
  int status = -1;
  std::string head, body;

  // The value of header `name` as sent (exact name, first one), or "" when absent.
  std::string header(const std::string& name) const {
    const std::string key = "\r\n" + name + ": ";
    const auto at = head.find(key);
    if (at == std::string::npos) return "";
    const auto from = at + key.size();
    return head.substr(from, head.find("\r\n", from) - from);
  }
  bool has_header(const std::string& name) const {
    return head.find("\r\n" + name + ":") != std::string::npos;
  }
};

// A loopback connection to `port` with `request` sent and reads timing out after `seconds`;
// -1 when it cannot connect.
inline int connect_and_send(int port, const std::string& request, int seconds) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return -1;
  }
  timeval tv{seconds, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  for (std::size_t done = 0; done < request.size();) {
    const ssize_t n = ::send(fd, request.data() + done, request.size() - done, MSG_NOSIGNAL);
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  return fd;
}

// One raw request on its own connection; the first response, split. `no_body`: the answer to a
// HEAD request (its Content-Length is the GET's, and no body follows).
inline Answer exchange(int port, const std::string& request, bool no_body = false) {
  Answer a;
  const int fd = connect_and_send(port, request, 15);
  if (fd < 0) return a;
  std::string in;
  char buf[8192];
  for (;;) {
    const auto end = in.find("\r\n\r\n");
    if (end != std::string::npos) {
      const auto cl = in.find("Content-Length: ");
      const std::size_t length =
          no_body || cl == std::string::npos || cl > end ? 0 : std::stoull(in.substr(cl + 16));
      if (in.size() >= end + 4 + length) {
        a.head = in.substr(0, end);
        a.body = in.substr(end + 4, length);
        a.status = std::atoi(in.c_str() + 9);
        break;
      }
    }
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    in.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return a;
}

// Everything the daemon sends on one connection until it closes it (or `seconds` pass).
inline std::string exchange_until_closed(int port, const std::string& request, int seconds) {
  const int fd = connect_and_send(port, request, seconds);
  if (fd < 0) return "";
  std::string in;
  char buf[8192];
  for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;)
    in.append(buf, static_cast<std::size_t>(n));
  ::close(fd);
  return in;
}

}  // namespace hbake::test
