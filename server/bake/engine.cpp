#include "bake/engine.hpp"

#include <malloc.h>

#include <algorithm>
#include <mutex>

#include "bake/cost_model.hpp"
#include "bake/device_bake.hpp"
#include "bake/engine_testing.hpp"
#include "bake/height_check.hpp"
#include "bake/horizon_pass.hpp"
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

std::vector<float> texel_heights_f32(const HeightField& field, double depth) {
  std::vector<float> out(field.values.size());
  const double scale = depth * field.width;
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = static_cast<float>(static_cast<double>(field.values[i]) * scale);
  return out;
}

const HorizonAlgorithm& horizon_algorithm(Algorithm a) {
  switch (a) {
    case Algorithm::march:
      return march_algorithm();
    case Algorithm::sweep:
      return sweep_algorithm();
    case Algorithm::exact:
      return exact_algorithm();
  }
  throw Error(ErrorCode::internal, "unknown horizon algorithm");
}

Engine::Engine(const std::string& device_selector, EngineOptions options)
    : device_(cl::Device::open(device_selector)), options_(options) {
  return_freed_planes_to_the_system();
  lanes_ = options_.lanes > 0 ? options_.lanes : default_lanes(device_.info());
  if (lanes_ != 1 && lanes_ != 2 && lanes_ != 4 && lanes_ != 8 && lanes_ != 16)
    throw Error(ErrorCode::invalid_spec, "lanes must be 1, 2, 4, 8 or 16", "lanes");
  if (options_.chunk_samples <= 0) options_.chunk_samples = default_chunk_samples(device_.info());
}

CostEstimate Engine::estimate(const BakeSpec& spec, int width, int height) const {
  return estimate_cost(spec, width, height, lanes_);
}

BakeOutput Engine::bake(const HeightField& field, const BakeSpec& spec,
                        const ProgressCallback& progress, const CancelToken* cancel,
                        const HeightField* albedo) {
  check_heights(field, spec.depth);  // METHOD 8: NaN/Inf and overflowing heights are errors
  check_albedo(field, albedo, spec);
  const Plan plan = plan_bake(spec, surface_facts(field, spec.depth, spec.borders));
  if (cancel && cancel->canceled()) throw Error(ErrorCode::canceled, "bake canceled");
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

// What the test-only entry points need of an engine.
struct EngineInternals {
  static DeviceBake bake_for(Engine& e, const BakeSpec& spec, const Plan& plan, int width,
                             int height) {
    return DeviceBake(e.device_, e.options_, e.lanes_, spec, plan, width, height, {}, nullptr);
  }
};

namespace testing {

std::vector<float> sweep_slopes(Engine& engine, const HeightField& field, const BakeSpec& spec,
                                int directions, double phase) {
  BakeSpec s = spec;
  s.horizon.algorithm = Algorithm::sweep;
  s.horizon.map_azimuths = directions;
  s.outputs = {MapKind::horizon};
  const Plan plan = plan_bake(s);
  DeviceBake run = EngineInternals::bake_for(engine, s, plan, field.width, field.height);
  run.upload_heights(field);
  PassContext& ctx = run.context();
  const std::size_t texels = static_cast<std::size_t>(field.width) * field.height;
  cl::Buffer out = ctx.create(texels * directions * sizeof(float));
  sweep_slopes_into(ctx, run.options(), out, directions, phase);
  std::vector<float> interleaved(texels * directions);
  ctx.device.read(out, interleaved.data(), interleaved.size() * sizeof(float));
  // Interleaved (texel, direction) -> planes (direction, texel).
  std::vector<float> planes(texels * directions);
  for (std::size_t i = 0; i < texels; ++i)
    for (int k = 0; k < directions; ++k) planes[k * texels + i] = interleaved[i * directions + k];
  return planes;
}

DeviceLayouts device_layouts(Engine& engine, const HeightField& field, const BakeSpec& spec) {
  BakeSpec s = spec;
  s.horizon.algorithm = Algorithm::sweep;
  s.outputs = {MapKind::ao};
  const Plan plan = plan_bake(s);
  DeviceBake run = EngineInternals::bake_for(engine, s, plan, field.width, field.height);
  run.upload_heights(field);
  PassContext& ctx = run.context();
  auto read = [&](const cl::Buffer& b) {
    std::vector<float> v(b.bytes() / sizeof(float));
    ctx.device.read(b, v.data(), v.size() * sizeof(float));
    return v;
  };
  DeviceLayouts out;
  out.grid = ctx.grid;
  out.texel_heights = ctx.texel_heights;
  out.padded = read(ctx.heights);
  out.strips = read(sweep_strips(ctx, run.options(), false));
  out.strips_transposed = read(sweep_strips(ctx, run.options(), true));
  return out;
}

std::vector<MapImage> integrate_horizons(Engine& engine, int width, int height,
                                         const std::vector<float>& normals,
                                         const std::vector<float>& slopes, int directions,
                                         const BakeSpec& spec) {
  const std::size_t texels = static_cast<std::size_t>(width) * height;
  if (width <= 0 || height <= 0 || directions <= 0 || normals.size() != 3 * texels ||
      slopes.size() != texels * directions)
    throw Error(ErrorCode::internal, "integrate_horizons: inconsistent sizes");
  BakeSpec s = spec;
  // Only the maps finalize.cl writes from normals and integrals.
  s.outputs.erase(
      std::remove_if(s.outputs.begin(), s.outputs.end(),
                     [](MapKind k) { return map_info(k).source != MapSource::finalize; }),
      s.outputs.end());
  if (s.scene) s.scene->interreflection.reset();  // bounces need heights to find q_k
  const Plan plan = plan_bake(s);
  DeviceBake run = EngineInternals::bake_for(engine, s, plan, width, height);
  run.upload_normals(normals);
  run.build(true);
  run.integrate_from_slopes(slopes, directions);
  run.finalize(directions);
  return run.finish().maps;
}

}  // namespace testing
}  // namespace hbake
