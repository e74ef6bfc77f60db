#include "bake/engine_testing.hpp"

#include "bake/device_bake.hpp"
#include "bake/horizon_pass.hpp"
#include "bake/planner.hpp"

namespace hbake {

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
