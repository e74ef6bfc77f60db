#include "service/disk_reserve.hpp"

#include <fcntl.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cstdio>
#include <system_error>

namespace hbake::service {

DiskReserve::DiskReserve(std::filesystem::path data_dir)
    : dir_(std::move(data_dir)), file_(dir_ / ".reserve") {
  std::lock_guard lock(mutex_);
  held_ = take();
}

bool DiskReserve::take() {
  const int fd = ::open(file_.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0600);
  if (fd < 0) return false;
  // Allocated blocks, not a sparse file: the space is really kept.
  const bool ok = ::posix_fallocate(fd, 0, static_cast<off_t>(kBytes)) == 0 && ::fsync(fd) == 0;
  ::close(fd);
  if (!ok) {
    std::error_code ec;
    std::filesystem::remove(file_, ec);
  }
  return ok;
}

std::uint64_t DiskReserve::free_bytes() const {
  struct statvfs s {};
  if (::statvfs(dir_.c_str(), &s) != 0) return UINT64_MAX;  // cannot tell: do not claim full
  return static_cast<std::uint64_t>(s.f_bavail) * s.f_frsize;
}

bool DiskReserve::release() {
  std::lock_guard lock(mutex_);
  if (!held_) return false;
  std::error_code ec;
  std::filesystem::remove(file_, ec);
  held_ = false;
  std::fprintf(stderr, "hbaked: the disk of %s is full: released its reserve of %llu MiB\n",
               dir_.c_str(), static_cast<unsigned long long>(kBytes >> 20));
  return !ec;
}

void DiskReserve::restore_if_room() {
  std::lock_guard lock(mutex_);
  if (held_ || free_bytes() < kBytes + kLowWater) return;
  held_ = take();
  if (held_) std::fprintf(stderr, "hbaked: the disk of %s has room again\n", dir_.c_str());
}

std::string DiskReserve::problem() {
  restore_if_room();
  std::lock_guard lock(mutex_);
  const std::uint64_t free = free_bytes();
  if (held_ && free >= kLowWater) return "";
  return "disk_full: " + std::to_string(free >> 10) + " KiB free on " + dir_.string() +
         (held_ ? "" : " (its reserve released)");
}

}  // namespace hbake::service
