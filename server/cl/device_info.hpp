// What a device is, as the OpenCL runtime reports it: identity, kind and limits. Plain data,
// shared by the device facade (devices.hpp) and the program cache's key (program_cache.hpp).
#pragma once

#include <cstdint>
#include <string>

namespace hbake::cl {

struct DeviceInfo {
  std::string id;        // stable: "<platform>:<index>", e.g. "pocl:0", "nvidia:1"
  std::string name;      // CL_DEVICE_NAME
  std::string platform;  // CL_PLATFORM_NAME
  std::string vendor;
  std::string version;         // CL_DEVICE_VERSION
  std::string driver_version;  // CL_DRIVER_VERSION
  std::string kind;            // "cpu", "gpu", "accelerator", "other"
  unsigned compute_units = 0;
  std::uint64_t global_memory_bytes = 0;
  std::uint64_t max_allocation_bytes = 0;
  int preferred_float_width = 1;  // CL_DEVICE_PREFERRED_VECTOR_WIDTH_FLOAT
};

}  // namespace hbake::cl
