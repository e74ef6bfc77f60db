#include "bake/work_groups.hpp"

#include <algorithm>

namespace hbake {

cl::DeviceInfo launch_view(const cl::DeviceInfo& device, LaunchPolicy policy) {
  cl::DeviceInfo view = device;
  if (policy == LaunchPolicy::cpu) view.kind = "cpu";
  if (policy == LaunchPolicy::gpu) view.kind = "gpu";
  return view;
}

int default_lanes(const cl::DeviceInfo& device) {
  if (device.kind != "cpu") return 1;
  int lanes = 1;
  while (lanes * 2 <= std::min(device.preferred_float_width, 16)) lanes *= 2;
  return lanes;
}

std::int64_t default_chunk_samples(const cl::DeviceInfo& device) {
  return device.kind == "gpu" ? 4'000'000'000LL : 150'000'000LL;
}

LaunchShape sweep_launch(const cl::DeviceInfo& device, std::size_t items,
                         std::size_t group_multiple, std::size_t max_group_size) {
  LaunchShape s;
  if (device.kind == "cpu") {
    s.global = {items, 1};
    s.local = {1, 1};
    return s;
  }
  const std::size_t group =
      std::max<std::size_t>(1, std::min(group_multiple, std::max<std::size_t>(max_group_size, 1)));
  s.global = {(items + group - 1) / group * group, 1};
  s.local = {group, 1};
  return s;
}

LaunchShape texel_launch(const cl::DeviceInfo& device, std::array<std::size_t, 2> global,
                         bool lane_packed) {
  LaunchShape s;
  s.global = global;
  if (device.kind != "cpu") return s;
  const std::size_t group = lane_packed ? kCpuLaneGroup : kCpuTexelGroup;
  s.global[0] = (global[0] + group - 1) / group * group;
  s.local = {group, 1};
  return s;
}

std::size_t sweep_scratch_bytes(const cl::DeviceInfo& device) {
  if (device.kind == "cpu") return kCpuSweepScratchBytes;
  // At most half the device's largest allocation (the scratch is one buffer, a few lines more).
  const std::size_t most = device.max_allocation_bytes > 0
                               ? static_cast<std::size_t>(device.max_allocation_bytes / 2)
                               : kCpuSweepScratchBytes;
  return std::max(kCpuSweepScratchBytes, std::min(std::size_t{256} << 20, most));
}

}  // namespace hbake
