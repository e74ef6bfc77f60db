// Room kept on the data dir's disk for the requests that free it. A full disk refuses every
// write, and a purge or a cancel writes too (the job store's journal): without room they fail and
// the API cannot make the space it needs. The daemon holds DATA/.reserve (kBytes, allocated), lets
// it go when such a request meets a full disk, and takes it back once there is room again.
// /readyz says disk_full while the reserve is released or the disk has less than kLowWater free.
#pragma once

#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>

namespace hbake::service {

class DiskReserve {
 public:
  static constexpr std::uint64_t kBytes = 8u << 20;
  static constexpr std::uint64_t kLowWater = 1u << 20;

  // Takes the reserve in `data_dir` when the disk has room for it (else it is taken later).
  explicit DiskReserve(std::filesystem::path data_dir);

  // Frees the reserve for a request that frees space; false when it was not held.
  bool release();
  // Takes the reserve back when the disk has room for it and kLowWater beside it.
  void restore_if_room();
  // "" while the disk has room; else why not, for /readyz ("disk_full: ...").
  std::string problem();

 private:
  bool take();  // under mutex_
  std::uint64_t free_bytes() const;

  std::filesystem::path dir_, file_;
  std::mutex mutex_;
  bool held_ = false;
};

}  // namespace hbake::service
