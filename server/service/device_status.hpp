// What the daemon tells of each of its devices (the scheduler's workers, scheduler.hpp): for
// /v1/devices, the farm's heartbeats and /metrics.
#pragma once

#include <string>

namespace hbake::service {

struct DeviceStatus {
  std::string id, name, kind;
  bool ready = false;
  std::string job;           // running job id, empty when idle
  int failures = 0;          // attempts in a row that ended with a device error
  long long failed = 0;      // attempts that ended with a device error, since start
  std::string last_error;    // the last of them
  bool quarantined = false;  // after kQuarantineAfter failures in a row: claims nothing more
};

// Device errors in a row after which a device is quarantined.
constexpr int kQuarantineAfter = 3;

}  // namespace hbake::service
