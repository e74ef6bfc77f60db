// A request's head (request line and header fields) as the HTTP front checks it before
// cpp-httplib parses it (http_front.hpp). The library is lenient where RFC 9112 tells a server to
// refuse: it takes `Content-Length : 5` as a field named "Content-Length " (and the body as the
// next request), keeps NUL and control bytes in values, silently skips a line that ends in a
// bare LF, and reads the first of two Content-Length fields. Such a head is answered 400 here,
// before any handler runs.
//
// Two fields are taken out of the library's hands. `Range`: its answer for a streamed file was
// malformed for several ranges and had no `Content-Range` on a 416; the file routes answer it
// themselves (HttpFront::request_range, byte_ranges.hpp). `Accept-Encoding`: without it the
// library compresses nothing, and no response is compressed (a compressed answer that carries a
// token or a caller's value beside a secret leaks the secret to whoever sees its length: BREACH).
#pragma once

#include <cstddef>
#include <optional>
#include <string>

namespace hbake::service::front {

// What the front took out of a head for the request's handlers.
struct TakenFields {
  std::optional<std::string> range;  // the Range field's value, when one was sent
};

// Checks the head buf[from, end) (`end` just past its CRLF CRLF). Accepted: the Range and
// Accept-Encoding lines are removed from buf, `end` moves back by what was removed, and the Range
// value is in `taken`; returns nullopt. Refused: buf is left as it was; returns why (400).
std::optional<std::string> check_head(std::string& buf, std::size_t from, std::size_t& end,
                                      TakenFields& taken);

// The whole 400 answer to a refused head: a JSON error (`malformed_request`) and Connection:
// close (what follows on the connection is no request boundary).
std::string head_refusal(const std::string& why);

}  // namespace hbake::service::front
