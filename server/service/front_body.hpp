// What the HTTP front's gate needs to know of a request's head before a handler runs
// (front_gate.hpp): the body it receives without a thread, so that slow bodies cost a socket and
// never the handler threads every other request needs (issue 29), and whose credential the
// request carries, for the per-token cap on requests in flight.
#pragma once

#include <cstddef>
#include <optional>
#include <string>

namespace hbake::service::front {

struct HeadFacts {
  // The body's length when the head declares exactly one well-formed Content-Length and no
  // Transfer-Encoding; nullopt otherwise (the handler's checks answer such a head).
  std::optional<std::size_t> length;
  // The `Expect: 100-continue` line, [begin, begin + size) in the buffer, when there is one.
  std::size_t expect_begin = 0, expect_size = 0;
  // A hash of the Authorization field's value; 0 when the head has none. (The gate keeps no
  // copy of a secret; two credentials sharing a hash share a cap, harmlessly.)
  std::size_t credential = 0;
};

// Scans the head buf[from, end) (`end` just past its CRLF CRLF).
HeadFacts scan_head_facts(const std::string& buf, std::size_t from, std::size_t end);

}  // namespace hbake::service::front
