#include "bake/engine.hpp"

#include <malloc.h>

#include <algorithm>
#include <mutex>

#include "bake/cost_model.hpp"
#include "bake/device_bake.hpp"
#include "bake/device_fit.hpp"
#include "bake/height_check.hpp"
#include "bake/horizon_pass.hpp"
#include "bake/program_variants.hpp"
#include "bake/work_groups.hpp"
#include "common/error.hpp"

namespace hbake {
namespace {

// A bake's buffers are planes of whole maps (PoCL keeps device buffers in host memory). glibc
// raises its mmap threshold to the largest block freed (up to 32 MiB), after which such planes
// come from the heap and a freed one stays in the process: the maps of a finished bake, or the
// sweep's slot planes during readback, would still count (measured: 288 vs 224 MiB at 2048²
// normal-only, 4.7 GiB at 4096² all maps). A fixed 1 MiB threshold maps every plane and returns
// it when freed; the price is the page faults of a fresh mapping (~4 ms per 64 MiB).
void return_freed_planes_to_the_system() {
  static std::once_flag once;
  std::call_once(once, [] { mallopt(M_MMAP_THRESHOLD, 1 << 20); });
}

}  // namespace

Engine::Engine(const std::string& device_selector, EngineOptions options)
    : device_(cl::Device::open(device_selector)), options_(options) {
  return_freed_planes_to_the_system();
  const cl::DeviceInfo launch = launch_view(device_.info(), options_.policy);
  lanes_ = options_.lanes > 0 ? options_.lanes : default_lanes(launch);
  if (!valid_lanes(lanes_))
    throw Error(ErrorCode::invalid_spec, "lanes must be 1, 2, 4, 8 or 16", "lanes");
  if (!valid_sweep_sampling(options_.sweep_sampling))
    throw Error(ErrorCode::invalid_spec, "sweep_sampling must be 0, 1, 2 or 3", "sweep_sampling");
  if (options_.chunk_samples <= 0) options_.chunk_samples = default_chunk_samples(launch);
}

CostEstimate Engine::estimate(const BakeSpec& spec, const Plan& plan, int width, int height) const {
  return estimate_cost(spec, plan, width, height, lanes_);
}

void Engine::check_fits(const BakeSpec& spec, const Plan& plan, int width, int height) const {
  if (!plan.on_device) return;  // the CPU reference holds no device buffer
  if (const std::string why =
          device_fit_problem(estimate(spec, plan, width, height), device_.info(), width, height);
      !why.empty())
    throw Error(ErrorCode::image_too_large, why);
}

BakeOutput Engine::bake(const HeightField& field, const BakeSpec& spec,
                        const ProgressCallback& progress, const CancelToken* cancel,
                        const HeightField* albedo) {
  return bake(field, spec, plan_bake(spec), progress, cancel, albedo);
}

BakeOutput Engine::bake(const HeightField& field, const BakeSpec& spec, const Plan& job_plan,
                        const ProgressCallback& progress, const CancelToken* cancel,
                        const HeightField* albedo) {
  check_heights(field, spec.depth);  // METHOD 8: NaN/Inf and overflowing heights are errors
  check_albedo(field, albedo, spec);
  const Plan plan =
      job_plan.surface
          ? job_plan
          : refine_with_surface(spec, job_plan, surface_facts(field, spec.depth, spec.borders));
  if (cancel && cancel->canceled()) throw Error(ErrorCode::canceled, "bake canceled");
  check_fits(spec, plan, field.width, field.height);
  if (!plan.on_device) {
    BakeOutput out = bake_exact(field, spec, plan, progress, cancel, albedo);
    out.plan = explain_plan(spec, plan, field.width, field.height, lanes_);
    return out;
  }

  DeviceBake run(device_, options_, lanes_, spec, plan, field.width, field.height, progress,
                 cancel);
  run.upload_heights(field);
  run.build();
  run.normals();
  run.surface_maps();
  run.horizon_integrate();
  run.horizon_map();
  run.light_shadows();
  run.finalize(spec.horizon.directions);
  run.bounce(albedo);
  BakeOutput out = run.finish();
  out.plan = explain_plan(spec, plan, field.width, field.height, lanes_);
  return out;
}

}  // namespace hbake
