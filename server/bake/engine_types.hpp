// What a bake takes and gives besides the heights and the spec: the engine's options, progress
// and cancel, and the maps with the facts of how they were made. Plain types, shared by the
// engine (engine.hpp), the device bake and its horizon passes.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/height_field.hpp"

namespace hbake {

class CancelToken {
 public:
  void cancel() { flag_.store(true, std::memory_order_relaxed); }
  bool canceled() const { return flag_.load(std::memory_order_relaxed); }

 private:
  std::atomic<bool> flag_{false};
};

struct BakeProgress {
  double fraction = 0.0;  // 0..1 over the whole bake
  std::string stage;
  // Seconds left: the cost model's estimate (cost_model.hpp), rescaled by the rate measured so
  // far once the bake is under way; < 0 when unknown.
  double eta_seconds = -1.0;
};
using ProgressCallback = std::function<void(const BakeProgress&)>;

struct StageTime {
  std::string stage;
  double seconds = 0.0;
};

struct BakeOutput {
  std::vector<MapImage> maps;  // in the order of spec.outputs
  std::vector<StageTime> stages;
  std::string device_id;  // "pocl:0", or "cpu-reference" for the exact path
  std::string device_name;
  // The OpenCL implementation that ran it (cl::DeviceInfo: CL_PLATFORM_NAME, CL_DEVICE_VERSION,
  // CL_DRIVER_VERSION), e.g. "rusticl", "OpenCL 3.0", "22.3.6"; empty for the exact path.
  std::string device_platform, device_version, driver_version;
  int lanes = 1;
  int chunks = 0;                          // horizon launches enqueued
  std::uint64_t device_bytes = 0;          // device buffers the bake held at once, at its peak
  std::uint64_t largest_buffer_bytes = 0;  // the largest single device buffer it allocated
  nlohmann::json plan;                     // explain_plan of what ran (planner.hpp)
};

// Which branch of the launch policy (work_groups.hpp) a bake takes: the device's own kind
// (automatic), or the CPU or GPU branch whatever the device is, so that tests run the GPU
// branch, the one production uses, on PoCL (issue 27 item 4).
enum class LaunchPolicy { automatic, cpu, gpu };

struct EngineOptions {
  int lanes = 0;  // texels per work-item; 0: the preferred float vector width on CPUs, 1 on GPUs
  std::int64_t chunk_samples = 0;  // march samples per launch; 0: default_chunk_samples
  // Sweep: directions swept before each integration launch (slot planes held at once; memory
  // is O(texels x sweep_batch), never O(texels x directions)). 0: one group. Rounded up to whole
  // groups of HB_DIR_GROUP = 4 directions, so it never changes the result.
  int sweep_batch = 0;
  // Sweep: how a texel between two lines takes its horizon (kernels/sweep_layout.cl):
  // 0 the nearest line's slope, 1 the two lines' slopes interpolated, 2 the nearest line's
  // horizon point seen from the texel, 3 both lines' points seen from the texel, interpolated
  // (default: the most accurate, docs/accuracy.md).
  int sweep_sampling = 3;
  // March with a scene's bounded search (METHOD 9): end each texel's search at its own bound
  // from a max-pyramid (search_bound.hpp) as well as at the global one. false: the global bound
  // only (tests and benchmarks compare the two).
  bool local_search_bound = true;
  // The launch policy's branch: lanes, chunking, work-group shapes and sweep scratch.
  LaunchPolicy policy = LaunchPolicy::automatic;
};

}  // namespace hbake
