#include "bake/device_fit.hpp"

#include <cstdio>

namespace hbake {

std::string human_bytes(std::uint64_t bytes) {
  char buf[32];
  if (bytes >= (std::uint64_t{1} << 30))
    std::snprintf(buf, sizeof buf, "%.1f GiB", static_cast<double>(bytes) / (1u << 30));
  else if (bytes >= (std::uint64_t{1} << 20))
    std::snprintf(buf, sizeof buf, "%.0f MiB", static_cast<double>(bytes) / (1u << 20));
  else
    std::snprintf(buf, sizeof buf, "%.0f KiB", static_cast<double>(bytes) / 1024.0);
  return buf;
}

std::string device_fit_problem(const CostEstimate& e, const cl::DeviceInfo& device, int width,
                               int height) {
  const bool total = device.global_memory_bytes > 0 && e.device_bytes > device.global_memory_bytes;
  const bool one =
      device.max_allocation_bytes > 0 && e.largest_buffer_bytes > device.max_allocation_bytes;
  if (!total && !one) return "";
  return "a " + std::to_string(width) + "x" + std::to_string(height) +
         " bake of these maps needs " + human_bytes(e.device_bytes) +
         " of device memory at its peak and " + human_bytes(e.largest_buffer_bytes) +
         " in its largest buffer; device " + device.id + " has " +
         human_bytes(device.global_memory_bytes) + " and allows " +
         human_bytes(device.max_allocation_bytes) +
         " per buffer: bake fewer maps, a smaller map, or on a device with more memory";
}

}  // namespace hbake
