#include "service/front_handlers.hpp"

#include <poll.h>
#include <unistd.h>

#include <cstdint>
#include <string>

#include "service/front_stream.hpp"

namespace hbake::service::front {

bool Handlers::run_request(Connection& c) {
  ConnStream stream(shared_, c);
  const bool last = shared_.stopping || c.served + 1 >= shared_.limits.max_requests_per_connection;
  bool closed_by_client = false;
  const bool ok =
      check_and_process(process_request_, stream, c, last, closed_by_client, c.buf, c.pos);
  c.scanned = 0;  // the check may have removed lines of the head: scan the rest afresh
  ++c.served;
  return ok && !closed_by_client && !last && !c.close_after;
}

bool Handlers::next_request_soon(Connection& c) {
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
      if (c.buffered() > shared_.limits.max_header_bytes) return false;  // the gate answers 431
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

void Handlers::loop() {
  for (;;) {
    Connection* c = nullptr;
    {
      std::unique_lock lock(shared_.work_mutex);
      shared_.work_cv.wait(lock, [&] { return !shared_.work.empty() || shared_.stopping; });
      if (shared_.work.empty()) return;
      c = shared_.work.front();
      shared_.work.pop_front();
    }
    shared_.in_handler++;
    bool keep = run_request(*c);
    // An answer still owed to a slow reader is the gate's to send: no next request here.
    while (keep && !shared_.stopping && c->out.empty() && next_request_soon(*c))
      keep = run_request(*c);
    shared_.in_handler--;
    c->close_after = c->close_after || !keep;
    {
      std::lock_guard lock(shared_.back_mutex);
      shared_.back.push_back(c);
    }
    const std::uint64_t one = 1;
    [[maybe_unused]] const auto w = ::write(shared_.wake_fd, &one, sizeof one);
  }
}

}  // namespace hbake::service::front
