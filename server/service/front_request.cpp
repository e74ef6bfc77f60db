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

const TakenFields*& current_taken() {
  static thread_local const TakenFields* current = nullptr;
  return current;
}

bool process(const ProcessRequest& process_request, httplib::Stream& stream, Connection& c,
             bool last, bool& closed_by_client, const TakenFields& taken) {
  Cleanups cleanups;
  current_connection() = &c;
  current_cleanups() = &cleanups;
  current_taken() = &taken;
  bool ok = false;
  try {
    ok = process_request(stream, last, closed_by_client);
  } catch (...) {
    // The library catches what handlers throw; anything else ends the connection only.
    ok = false;
  }
  current_connection() = nullptr;
  current_cleanups() = nullptr;
  current_taken() = nullptr;
  for (auto& f : cleanups) f();
  return ok;
}

bool check_and_process(const ProcessRequest& process_request, httplib::Stream& stream,
                       Connection& c, bool last, bool& closed_by_client, std::string& buf,
                       std::size_t from) {
  std::size_t scanned = from;
  std::size_t end = headers_end(buf, from, scanned);
  TakenFields taken;
  if (end != std::string::npos)
    if (const auto why = check_head(buf, from, end, taken)) {
      const std::string answer = head_refusal(*why);
      stream.write(answer.data(), answer.size());
      c.close_after = true;
      return false;
    }
  return process(process_request, stream, c, last, closed_by_client, taken);
}

}  // namespace hbake::service::front
