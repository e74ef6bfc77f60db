// How each device runs the engine's kernels, chosen from its properties in one place: the lane
// width (texels or lines per work-item) and the work-group shape of the sweep's launches.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "bake/engine_types.hpp"
#include "cl/devices.hpp"

namespace hbake {

// The device as the launch policy sees it: the device's own properties (vector width, largest
// allocation), its kind replaced by "cpu" or "gpu" when `policy` forces a branch. Every function
// below reads the device's kind only to pick its branch, so a forced view runs exactly the code
// that a device of that kind gets.
cl::DeviceInfo launch_view(const cl::DeviceInfo& device, LaunchPolicy policy);

// Texels per work-item when the engine is not told: on CPUs the device's preferred float vector
// width (a power of two, at most 16: PoCL on AVX-512 gives 16), so one work-item fills a vector
// register; on GPUs 1, their SIMD runs across work-items already.
int default_lanes(const cl::DeviceInfo& device);

// March samples per launch (rows x directions x steps of one march_integrate call) when the
// engine is not told: on CPUs 150 M (about a tenth of a second on PoCL, so progress and cancel
// stay fine-grained), on GPUs 4,000 M (a launch of a few tens of milliseconds fills the device
// instead of hundreds of tiny launches; the value is a plan, not yet measured on a GPU here).
std::int64_t default_chunk_samples(const cl::DeviceInfo& device);

struct LaunchShape {
  std::array<std::size_t, 2> global{0, 0};
  std::array<std::size_t, 2> local{0, 0};  // {0, 0}: the runtime's choice
};

// A sweep launch of `items` work-items (each LANES adjacent lines, one long walk apiece):
// - CPUs: one work-item per work-group, so the runtime spreads a launch's few long work-items
//   over every core (PoCL runs a work-group on one thread);
// - GPUs and others: groups of the kernel's preferred multiple (a warp: 32 on NVIDIA, a
//   wavefront: 64 on AMD), at most its largest group, the global size rounded up to whole groups
//   (the kernel returns for lines past the launch's end). Left to itself a runtime may pick a
//   group of 1 for a line count with no small divisor, idling 31 of 32 SIMD lanes.
LaunchShape sweep_launch(const cl::DeviceInfo& device, std::size_t items,
                         std::size_t group_multiple, std::size_t max_group_size);

// Work-items per work-group along a row for every other 2-D launch on CPUs: PoCL compiles a
// work-group function per (kernel, group size) the first time it meets one, so a group size the
// runtime derived from each map's width cost a new map size about 0.45 s of compiles (1536², the
// first bake against the second); fixed sizes cost nothing after the first bake of any size.
// 64 texels for per-texel kernels, 16 work-items of LANES texels (or lines) for lane-packed ones
// (as fast as the runtime's choice at 2048² in hbake_bench; per-texel kernels faster).
constexpr std::size_t kCpuTexelGroup = 64, kCpuLaneGroup = 16;

// A 2-D launch over `global` work-items (dimension 0 along a row): on CPUs a fixed work-group
// {kCpuTexelGroup or kCpuLaneGroup, 1} with dimension 0 rounded up to whole groups (every such
// kernel returns for work-items past the map's stride); elsewhere the runtime's choice.
LaunchShape texel_launch(const cl::DeviceInfo& device, std::array<std::size_t, 2> global,
                         bool lane_packed);

// The sweep's hull-stack scratch per launch, which sets how many lines one launch walks: on
// CPUs 16 MiB (1024 lines of 2048 entries: a few launches per direction keep progress and cancel
// fine-grained); on GPUs 256 MiB, so a direction's
// lines (width + height: 16,384 at 8192²) are one launch of thousands of work-items instead of
// 1,024 lines on a device that runs tens of thousands at once (at most half its largest
// allocation).
std::size_t sweep_scratch_bytes(const cl::DeviceInfo& device);
constexpr std::size_t kCpuSweepScratchBytes = std::size_t{16} << 20;

}  // namespace hbake
