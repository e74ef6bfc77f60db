// The stream a handler thread reads one connection's request from and writes its answer to
// (cpp-httplib's Stream): the buffered header bytes first, then the body from the socket at the
// minimum average rate once the grace period is over. Writes go to the socket while it takes
// them; what a slow peer does not take is owed (front_outbox.hpp), up to the handler's send
// buffer, and sent by the gate after the handler is done; beyond it the write waits at the
// minimum send rate, and a peer slower than that is cut off.
#pragma once

#include <httplib.h>
#include <sys/types.h>

#include <cstddef>
#include <string>

#include "service/front_connection.hpp"
#include "service/front_shared.hpp"

namespace hbake::service::front {

class ConnStream final : public httplib::Stream {
 public:
  ConnStream(Shared& f, Connection& c) : f_(f), c_(c), start_(Clock::now()) {}

  bool is_readable() const override;
  bool is_writable() const override;
  ssize_t read(char* ptr, std::size_t size) override;
  ssize_t write(const char* ptr, std::size_t size) override;
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.remote_ip;
    port = c_.remote_port;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.local_ip;
    port = c_.local_port;
  }
  socket_t socket() const override { return c_.fd; }

 private:
  Shared& f_;
  Connection& c_;
  Clock::time_point start_;
  std::size_t from_socket_ = 0;
};

}  // namespace hbake::service::front
