#include "service/front_request.hpp"

namespace hbake::service::front {

Connection*& current_connection() {
  static thread_local Connection* current = nullptr;
  return current;
}

Cleanups*& current_cleanups() {
  static thread_local Cleanups* current = nullptr;
  return current;
}

bool process(const ProcessRequest& process_request, httplib::Stream& stream, Connection& c,
             bool last, bool& closed_by_client) {
  Cleanups cleanups;
  current_connection() = &c;
  current_cleanups() = &cleanups;
  bool ok = false;
  try {
    ok = process_request(stream, last, closed_by_client);
  } catch (...) {
    // The library catches what handlers throw; anything else ends the connection only.
    ok = false;
  }
  current_connection() = nullptr;
  current_cleanups() = nullptr;
  for (auto& f : cleanups) f();
  return ok;
}

}  // namespace hbake::service::front
