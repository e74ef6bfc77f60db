// The HTTP front's handler threads: each takes a connection whose request headers are complete
// from the gate, runs its request (and the next ones that follow within a moment) through the
// library, and hands the connection back.
#pragma once

#include "service/front_connection.hpp"
#include "service/front_request.hpp"
#include "service/front_shared.hpp"

namespace hbake::service::front {

class Handlers {
 public:
  Handlers(Shared& shared, const ProcessRequest& process_request)
      : shared_(shared), process_request_(process_request) {}

  // One handler thread's life, until the front stops.
  void loop();

 private:
  // The request whose headers are in c.buf, on this thread. False: close the connection.
  bool run_request(Connection& c);
  // On a kept-alive connection the next request often follows within a moment (a client
  // polling status): wait that moment here and serve it on this thread, instead of two hand-offs
  // through the event thread. True when the next request's headers are complete in c.buf.
  static constexpr int kLingerMs = 2;
  bool next_request_soon(Connection& c);

  Shared& shared_;
  const ProcessRequest& process_request_;
};

}  // namespace hbake::service::front
