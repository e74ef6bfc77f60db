// The bake engine: height field + spec -> maps, on one OpenCL device (or the CPU reference for
// algorithm "exact"). Work is enqueued in chunks (row bands x direction batches); between chunks
// the engine reports progress and checks the cancel token, so a cancel takes effect within one
// chunk and no launch runs long enough to trip a GPU watchdog.
//
// Error contract: Error(canceled) when the token is set; Error(device) on OpenCL failure;
// Error(invalid_spec) for a spec the engine cannot run. Memory is O(texels x outputs), never
// O(texels x directions).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bake/cost_model.hpp"
#include "bake/engine_types.hpp"
#include "bake/planner.hpp"
#include "bake/spec.hpp"
#include "cl/devices.hpp"
#include "common/height_field.hpp"

namespace hbake {

class Engine {
 public:
  explicit Engine(const std::string& device_selector = "any", EngineOptions options = {});

  // Bakes `plan` (planner.hpp), the one a job was planned with; a plan made before the heights
  // were read is refined by them here (refine_with_surface). albedo: the job's albedo image
  // (METHOD 7, scene.interreflection.albedo "map"), one channel in [0, 1], the height map's size
  // (check_albedo); nullptr when the spec does not use one.
  BakeOutput bake(const HeightField& field, const BakeSpec& spec, const Plan& plan,
                  const ProgressCallback& progress = {}, const CancelToken* cancel = nullptr,
                  const HeightField* albedo = nullptr);
  // For callers that hold no plan (tests, benches): plan_bake(spec), then as above.
  BakeOutput bake(const HeightField& field, const BakeSpec& spec,
                  const ProgressCallback& progress = {}, const CancelToken* cancel = nullptr,
                  const HeightField* albedo = nullptr);

  // Time and memory of a bake of `plan` before it runs (cost_model.hpp) for this engine's lane
  // width; the time is the reference machine's (device_speed 1).
  CostEstimate estimate(const BakeSpec& spec, const Plan& plan, int width, int height) const;
  // Refuses, before any work, a bake this device cannot hold: Error(image_too_large) naming the
  // bake's peak device memory and largest buffer and the device's limits (device_fit.hpp).
  // bake() calls it; callers that know the size before decoding call it then.
  void check_fits(const BakeSpec& spec, const Plan& plan, int width, int height) const;

  const cl::DeviceInfo& device_info() const { return device_.info(); }
  int lanes() const { return lanes_; }

 private:
  // Test-only entry points (engine_testing.hpp) reach the device through it (engine.cpp).
  friend struct EngineInternals;
  cl::Device device_;
  EngineOptions options_;
  int lanes_ = 1;
};

}  // namespace hbake
