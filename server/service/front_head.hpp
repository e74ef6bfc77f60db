// A request's head (request line and header fields) as the HTTP front checks it before
// cpp-httplib parses it (http_front.hpp). The library is lenient where RFC 9112 tells a server to
// refuse: it takes `Content-Length : 5` as a field named "Content-Length " (and the body as the
// next request), keeps NUL and control bytes in values, silently skips a line that ends in a
// bare LF, and reads the first of two Content-Length fields. Such a head is answered 400 here,
// before any handler runs.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace hbake::service::front {

// Checks the head `head` (a request line and header fields, ending in CRLF CRLF): nullopt when
// the library may parse it, otherwise why it is refused (400).
std::optional<std::string> check_head(std::string_view head);

// The whole 400 answer to a refused head: a JSON error (`malformed_request`) and Connection:
// close (what follows on the connection is no request boundary).
std::string head_refusal(const std::string& why);

}  // namespace hbake::service::front
