// The bake engine: height field + spec -> maps, on one OpenCL device (or the CPU reference for
// algorithm "exact"). Work is enqueued in chunks (row bands x direction batches); between chunks
// the engine reports progress and checks the cancel token, so a cancel takes effect within one
// chunk and no launch runs long enough to trip a GPU watchdog.
//
// Error contract: Error(canceled) when the token is set; Error(device) on OpenCL failure;
// Error(invalid_spec) for a spec the engine cannot run. Memory is O(texels x outputs), never
// O(texels x directions).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bake/cost_model.hpp"
#include "bake/planner.hpp"
#include "bake/spec.hpp"
#include "cl/devices.hpp"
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
  int lanes = 1;
  int chunks = 0;                  // horizon launches enqueued
  std::uint64_t device_bytes = 0;  // device buffers the bake held at once, at its peak
  nlohmann::json plan;             // explain_plan of what ran (planner.hpp)
};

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
};

class Engine {
 public:
  explicit Engine(const std::string& device_selector = "any", EngineOptions options = {});

  // albedo: the job's albedo image (METHOD 7, scene.interreflection.albedo "map"), one channel
  // in [0, 1], the height map's size (check_albedo); nullptr when the spec does not use one.
  BakeOutput bake(const HeightField& field, const BakeSpec& spec,
                  const ProgressCallback& progress = {}, const CancelToken* cancel = nullptr,
                  const HeightField* albedo = nullptr);

  // Time and memory of a bake before it runs (cost_model.hpp) for this engine's lane width;
  // the time is the reference machine's (device_speed 1).
  CostEstimate estimate(const BakeSpec& spec, int width, int height) const;

  const cl::DeviceInfo& device_info() const { return device_.info(); }
  int lanes() const { return lanes_; }

 private:
  // Test-only entry points (engine_testing.hpp) reach the device through it (engine.cpp).
  friend struct EngineInternals;
  cl::Device device_;
  EngineOptions options_;
  int lanes_ = 1;
};

// Heights in texel units for the kernels: H = h * depth * width (METHOD 2), computed in double.
std::vector<float> texel_heights_f32(const HeightField& field, double depth);

}  // namespace hbake
