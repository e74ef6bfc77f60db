// What a connection of the HTTP front owes its peer: the bytes of an answer not yet sent, then
// the range of a file a route left to the front (HttpFront::send_file), and how fast the peer
// has been taking them. A handler thread leaves an answer here when the peer reads slowly; the
// gate (front_gate.hpp) sends the rest without a thread, at the peer's pace, and drops a peer
// slower than the minimum send rate (issue 29: slow readers cost a socket, not a thread).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <string>

#include "service/front_limits.hpp"

namespace hbake::service::front {

using Clock = std::chrono::steady_clock;

class Outbox {
 public:
  Outbox() = default;
  Outbox(const Outbox&) = delete;
  Outbox& operator=(const Outbox&) = delete;
  ~Outbox() { drop(); }

  // Nothing owed.
  bool empty() const { return unsent() == 0 && file_left_ == 0; }
  // Bytes held in memory, not yet sent.
  std::size_t unsent() const { return (bytes_.size() - at_) + (piece_.size() - piece_at_); }

  // Owes `n` more bytes; the rate clock starts when an empty outbox begins owing.
  void owe(const char* p, std::size_t n);
  // Owes bytes [first, first + length) of the open file `fd`, sent after every byte owed
  // (before or after this call: a route leaves its file before the library writes the head).
  // The outbox closes `fd`. One file per answer: a second is refused (false, `fd` closed).
  bool owe_file(int fd, std::uint64_t first, std::uint64_t length);
  // Closes the file and forgets what is owed (the connection is closing).
  void drop();

  // The next bytes to send, reading the file's next piece when memory holds none; empty when
  // nothing is owed, or the file could not be read (then `failed()`).
  std::string_view next();
  // `n` bytes of next() went out.
  void sent(std::size_t n);
  bool failed() const { return failed_; }

  // When the peer has been too slow: the grace after it began to owe, plus the time the bytes
  // taken since would need at the minimum rate. Far away when no minimum is set.
  Clock::time_point deadline(const FrontLimits& l) const;

 private:
  std::string bytes_;
  std::size_t at_ = 0;
  int fd_ = -1;
  std::uint64_t file_at_ = 0, file_left_ = 0;
  std::string piece_;  // read from the file, not yet sent
  std::size_t piece_at_ = 0;
  bool failed_ = false;
  Clock::time_point owed_since_;
  std::uint64_t taken_ = 0;  // bytes sent since owed_since_
};

}  // namespace hbake::service::front
