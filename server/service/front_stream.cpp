#include "service/front_stream.hpp"

#include <poll.h>
#include <sys/socket.h>

#include <algorithm>
#include <chrono>
#include <cstring>

namespace hbake::service::front {

bool ConnStream::is_readable() const {
  if (c_.buffered() > 0 || (c_.ssl && SSL_pending(c_.ssl) > 0)) return true;
  pollfd p{c_.fd, POLLIN, 0};
  return ::poll(&p, 1, 0) > 0;
}

bool ConnStream::is_writable() const {
  if (f_.abort_io || c_.close_after) return false;
  // A peer that hung up: an event stream ends here rather than at its next write.
  char probe;
  const ssize_t r = ::recv(c_.fd, &probe, 1, MSG_PEEK | MSG_DONTWAIT);
  return r != 0;  // write() waits, if the peer is slow, at the minimum send rate
}

ssize_t ConnStream::read(char* ptr, std::size_t size) {
  if (c_.buffered() > 0) {
    const std::size_t n = std::min(size, c_.buffered());
    std::memcpy(ptr, c_.buf.data() + c_.pos, n);
    c_.consume(n);
    return static_cast<ssize_t>(n);
  }
  // The body (or anything past the buffered headers): at the minimum average rate once the
  // grace period is over.
  for (;;) {
    const ssize_t r = raw_read(c_, ptr, size);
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
            : static_cast<long long>(from_socket_ * 1000 / f_.limits.min_body_bytes_per_second));
    const auto until = start_ + f_.limits.body_grace + allowance;
    if (!wait_for(c_, c_.wants_write ? POLLOUT : POLLIN, until, f_.abort_io)) {
      c_.close_after = true;
      f_.timed_out++;
      return -1;
    }
    c_.wants_write = false;
  }
}

ssize_t ConnStream::write(const char* ptr, std::size_t size) {
  if (c_.close_after) return -1;
  Outbox& out = c_.out;
  std::size_t done = 0;
  // Straight to the socket while nothing is owed before these bytes; the rest is owed, and the
  // gate sends it once the handler is done (front_outbox.hpp).
  while (out.empty() && done < size) {
    const ssize_t r = raw_write(c_, ptr + done, size - done);
    if (r <= 0) break;
    done += static_cast<std::size_t>(r);
  }
  out.owe(ptr + done, size - done);
  // More owed than a handler may leave to the gate: wait here, at the minimum send rate.
  for (;;) {
    const Sent s = send_owed(c_);
    if (s == Sent::failed) break;
    if (out.unsent() <= f_.limits.handler_send_buffer) return static_cast<ssize_t>(size);
    if (!wait_for(c_, s == Sent::wants_read ? POLLIN : POLLOUT, out.deadline(f_.limits),
                  f_.abort_io)) {
      if (!f_.abort_io) f_.timed_out++;
      break;
    }
  }
  c_.close_after = true;
  out.drop();
  return -1;
}

}  // namespace hbake::service::front
