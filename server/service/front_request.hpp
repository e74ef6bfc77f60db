// One request through cpp-httplib's parser, router and response writer (Server's protected
// process_request, reached through a ProcessRequest the front makes), with what the request's
// thread knows while it runs: its connection (for the logger, which closes it on
// `Connection: close`), the callbacks HttpFront::at_request_end collects and the fields the
// front took out of its head (front_head.hpp) for HttpFront::request_range.
#pragma once

#include <httplib.h>

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "service/front_connection.hpp"
#include "service/front_head.hpp"

namespace hbake::service::front {

// The library's process_request on `stream`: false to close the connection.
using ProcessRequest =
    std::function<bool(httplib::Stream& stream, bool last, bool& closed_by_client)>;

using Cleanups = std::vector<std::function<void()>>;

// The connection, the request-end callbacks and the taken fields of the request this thread
// runs; null outside one.
Connection*& current_connection();
Cleanups*& current_cleanups();
const TakenFields*& current_taken();

// One request through the library with its request-end callbacks.
bool process(const ProcessRequest& process_request, httplib::Stream& stream, Connection& c,
             bool last, bool& closed_by_client, const TakenFields& taken);

// The head buffered in buf[from..] (complete: it ends in CRLF CRLF) checked and trimmed
// (check_head), then run through the library. A refused head is answered 400 on `stream` and
// closes the connection (false).
bool check_and_process(const ProcessRequest& process_request, httplib::Stream& stream,
                       Connection& c, bool last, bool& closed_by_client, std::string& buf,
                       std::size_t from);

}  // namespace hbake::service::front
