#include "service/front_outbox.hpp"

#include <unistd.h>

#include <algorithm>

namespace hbake::service::front {
namespace {

// A file is read a piece at a time: what one connection holds in memory while its peer reads.
constexpr std::size_t kPiece = 64 << 10;

}  // namespace

void Outbox::owe(const char* p, std::size_t n) {
  if (n == 0) return;
  if (empty()) {
    owed_since_ = Clock::now();
    taken_ = 0;
  }
  if (at_ > 0 && at_ == bytes_.size()) {
    bytes_.clear();
    at_ = 0;
  }
  bytes_.append(p, n);
}

bool Outbox::owe_file(int fd, std::uint64_t first, std::uint64_t length) {
  if (fd_ >= 0) {
    ::close(fd);
    return false;
  }
  if (length == 0) {
    ::close(fd);
    return true;
  }
  if (empty()) {
    owed_since_ = Clock::now();
    taken_ = 0;
  }
  fd_ = fd;
  file_at_ = first;
  file_left_ = length;
  return true;
}

void Outbox::drop() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  file_left_ = 0;
  bytes_.clear();
  at_ = 0;
  piece_.clear();
  piece_at_ = 0;
}

std::string_view Outbox::next() {
  if (at_ < bytes_.size()) return std::string_view(bytes_).substr(at_);
  if (piece_at_ < piece_.size()) return std::string_view(piece_).substr(piece_at_);
  if (file_left_ == 0 || failed_) return {};
  piece_.resize(static_cast<std::size_t>(std::min<std::uint64_t>(kPiece, file_left_)));
  piece_at_ = 0;
  const ssize_t got = ::pread(fd_, piece_.data(), piece_.size(), static_cast<off_t>(file_at_));
  if (got <= 0) {  // a file cut short under us (outputs are immutable: never) ends the answer
    failed_ = true;
    piece_.clear();
    return {};
  }
  piece_.resize(static_cast<std::size_t>(got));
  file_at_ += static_cast<std::uint64_t>(got);
  file_left_ -= static_cast<std::uint64_t>(got);
  if (file_left_ == 0) {
    ::close(fd_);
    fd_ = -1;
  }
  return piece_;
}

void Outbox::sent(std::size_t n) {
  taken_ += n;
  if (at_ < bytes_.size()) {
    at_ += n;
    if (at_ == bytes_.size()) {
      bytes_.clear();
      at_ = 0;
    }
    return;
  }
  piece_at_ += n;
  if (piece_at_ == piece_.size()) {
    piece_.clear();
    piece_at_ = 0;
  }
}

Clock::time_point Outbox::deadline(const FrontLimits& l) const {
  if (l.min_send_bytes_per_second == 0) return Clock::time_point::max();
  return owed_since_ + l.send_grace +
         std::chrono::milliseconds(taken_ * 1000 / l.min_send_bytes_per_second);
}

}  // namespace hbake::service::front
