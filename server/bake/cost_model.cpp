#include "bake/cost_model.hpp"

#include <algorithm>
#include <cmath>

#include "bake/planner.hpp"

namespace hbake {
namespace {

// Fitted to bench/accuracy.sh's timings (docs/accuracy.md, "Cost model"): seconds per unit of
// work on the reference machine. The per-direction costs grow slowly with the map's size
// (caches: the sweep walks whole lines, 2x per texel from 512^2 to 2048^2), modelled as
// (size / 512)^exponent. Regenerate them when the kernels change.
struct Coefficients {
  double fixed = 0.005;                 // per bake: program cache lookups, launches, small buffers
  double per_texel = 1.4e-7;            // upload, normals, finalize, readback
  double march_sample_wrap = 4.6e-10;   // per texel x direction x march step (early exits
  double march_sample_clamp = 3.5e-10;  // included, as on the benchmark terrain)
  double march_exponent = 0.1;
  double sweep_wrap = 7.6e-9;  // per texel x direction: sweep, pre-roll and integration
  double sweep_clamp = 6.0e-9;
  double sweep_exponent = 0.5;
  double exact = 1.5e-6;  // per texel x direction, CPU reference
};
constexpr Coefficients kReference{};

}  // namespace

SweepSizing sweep_sizing(int width, int height, bool wrap, int lanes, int directions,
                         int batch_option) {
  SweepSizing s;
  const int longest = std::max(width, height);
  s.preroll_cap = 2 * longest;
  const int walk = wrap ? s.preroll_cap + longest : longest;
  s.stack_cap = 1;
  while (s.stack_cap < walk && s.stack_cap < 2048) s.stack_cap *= 2;
  s.stack_lines =
      std::clamp(static_cast<int>((32 << 20) / (8LL * s.stack_cap)) / lanes * lanes, lanes, 1024);
  s.batch = std::clamp(batch_option > 0 ? batch_option : 8, 1, std::max(1, directions));
  const int stride = (width + lanes - 1) / lanes * lanes;
  s.slot_stride = stride + 1;
  s.slot_plane = s.slot_stride * (height + 1);
  s.slot_bytes = static_cast<std::uint64_t>(s.slot_plane) * 2 * s.batch * sizeof(float);
  s.stack_bytes = static_cast<std::uint64_t>(s.stack_cap) * (s.stack_lines + lanes) * 8;
  return s;
}

CostEstimate estimate_cost(const BakeSpec& spec, int width, int height, int lanes,
                           double device_speed) {
  const Plan plan = plan_bake(spec);
  const double texels = static_cast<double>(width) * height;
  const HorizonSettings& h = spec.horizon;
  const Coefficients& k = kReference;
  CostEstimate e;

  const bool wrap = spec.borders == Borders::wrap;
  const double scale = std::max(width, height) / 512.0;
  auto per_direction = [&]() {
    switch (h.algorithm) {
      case Algorithm::march:
        return (wrap ? k.march_sample_wrap : k.march_sample_clamp) * h.steps *
               std::pow(scale, k.march_exponent);
      case Algorithm::sweep:
        return (wrap ? k.sweep_wrap : k.sweep_clamp) * std::pow(scale, k.sweep_exponent);
      case Algorithm::exact:
        return k.exact;
    }
    return 0.0;
  };
  const double dirs =
      (plan.horizon_integrate ? h.directions : 0) + (plan.horizon_map ? h.map_azimuths : 0);
  e.horizon_seconds = texels * dirs * per_direction();
  double surface_seconds = 0.0;  // maps with their own kernel (maps.hpp SurfaceKernel)
  for (MapKind m : plan.surface_maps) {
    const SurfaceKernel& sk = *map_info(m).surface;
    surface_seconds += texels * sk.samples_per_texel(spec) * sk.seconds_per_texel;
  }
  e.seconds = k.fixed +
              (plan.normals || plan.horizon_map || !plan.surface_maps.empty() ? texels * k.per_texel
                                                                              : 0.0) +
              e.horizon_seconds + surface_seconds;
  e.seconds *= device_speed;
  e.horizon_seconds *= device_speed;

  // Memory: the engine's buffers (engine.cpp, DeviceBake), O(texels x outputs).
  const std::uint64_t n = static_cast<std::uint64_t>(width) * height;
  const std::uint64_t stride = (width + lanes - 1) / lanes * lanes;
  const std::uint64_t plane = stride * height * sizeof(float);
  const std::uint64_t guard = lanes + 1;
  const std::uint64_t heights = (width + 2 * guard) * height * sizeof(float);
  std::uint64_t dev = 0, host = n * sizeof(float) * 2;  // field + texel heights
  std::uint64_t outputs = 0;
  for (MapKind m : spec.outputs) outputs += n * sizeof(float) * map_info(m).channels(spec).size();
  if (h.algorithm == Algorithm::exact) {
    e.device_bytes = 0;
    e.host_bytes = host + outputs * 2;  // every map is produced, then the wanted ones kept
    return e;
  }
  dev += heights;
  host += heights;
  if (plan.normals) dev += 3 * plane;
  for (Accumulator a : plan.accumulators) dev += accumulator_info(a).planes * plane;
  dev += outputs;
  // Small tables (one entry per direction) and 4-byte placeholders for unused kernel arguments.
  dev += 16 * static_cast<std::uint64_t>(h.directions + h.map_azimuths) + 4 * 16;
  if (h.algorithm == Algorithm::sweep && (plan.horizon_integrate || plan.horizon_map)) {
    // The walk frames in column strips (each twice its padded size): the map and its transpose.
    // Strip k holds padded columns [k L, k L + 2 L) of every row (engine.cpp upload_strips).
    auto strips = [&](std::uint64_t padded_stride, std::uint64_t rows) {
      return (padded_stride + lanes - 1) / lanes * rows * 2 * lanes * sizeof(float);
    };
    const std::uint64_t transposed = (height + 2 * guard) * width * sizeof(float);
    const std::uint64_t strip_bytes =
        strips(width + 2 * guard, height) + strips(height + 2 * guard, width);
    dev += strip_bytes;
    host += transposed + strip_bytes;
    const SweepSizing s =
        sweep_sizing(width, height, spec.borders == Borders::wrap, lanes, h.directions, 0);
    dev += s.slot_bytes + s.stack_bytes;
  }
  e.device_bytes = dev;
  e.host_bytes = host + outputs;
  return e;
}

double calibrated_eta(const CostEstimate& estimate, double elapsed, double fraction) {
  fraction = std::clamp(fraction, 0.0, 1.0);
  const double model_left = estimate.seconds * (1.0 - fraction);
  if (fraction <= 0.0 || elapsed <= 0.0) return model_left;
  const double measured_left = elapsed / fraction * (1.0 - fraction);
  // Trust the measurement more as more of the bake is done (fully past a quarter).
  const double w = std::min(1.0, fraction / 0.25);
  return (1.0 - w) * model_left + w * measured_left;
}

}  // namespace hbake
