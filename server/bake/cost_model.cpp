#include "bake/cost_model.hpp"

#include <algorithm>
#include <cmath>

#include "bake/horizon_algorithm.hpp"
#include "bake/plan.hpp"

namespace hbake {
namespace {

// Fitted to bench/accuracy.sh's timings (docs/accuracy.md, "Cost model"): seconds per unit of
// work on the reference machine, for what every bake does whatever its horizon algorithm. Each
// algorithm's own per-direction cost is its HorizonAlgorithm's (horizon_pass.hpp). Regenerate
// them when the kernels change.
struct Coefficients {
  double fixed = 0.005;       // per bake: program cache lookups, launches, small buffers
  double per_texel = 1.4e-7;  // upload, normals, finalize, readback
  // The process's runtime beside the bake's own buffers (the shared libraries, about 130 MiB
  // resident of them for the 262 that OpenImageIO brings; PoCL 3.1's LLVM, the built kernels, the
  // thread pool): the peak RSS of hbake_bench less the model's bytes, 182-211 MiB from 64² to
  // 8192², normal-only and every map, on a quiet machine (docs/BENCHMARKS.md "Peak memory"; under
  // memory pressure the libraries' pages leave RSS, which is how an earlier fit on a loaded
  // machine found 84-96 MiB).
  std::uint64_t runtime_bytes = 200ull << 20;
};
constexpr Coefficients kReference{};

// METHOD 7's bounces: each one a full-range march over the spec's directions at
// plan.bounce_steps samples, a second march per slice up to its point (bounce.cl march_reach)
// and a gather. Per texel x direction x sample, fitted to docs/scenes.md (1024², D = 32, 128
// samples: the bounce stage took 24-34 s on the six maps, 6-8e-9 s per sample); the exact path
// walks the exact horizons again per bounce (its own per texel x direction cost, twice).
constexpr double kBounceSecondsPerSample = 7e-9;
double bounce_seconds(const BakeSpec& spec, const Plan& plan, int width, int height) {
  if (plan.bounces == 0) return 0.0;
  const double texels = static_cast<double>(width) * height;
  const double per_direction =
      spec.horizon.algorithm == Algorithm::exact
          ? 2.0 *
                horizon_algorithm(Algorithm::exact).seconds_per_texel_direction(spec, width, height)
          : kBounceSecondsPerSample * plan.bounce_steps;
  return plan.bounces * texels * spec.horizon.directions * per_direction;
}

// Its buffers: the gathered sums (5 planes), the bounce-0 maps kept as the base, the albedo
// plane (albedo "map"), directions.
std::uint64_t bounce_bytes(const BakeSpec& spec, const Plan& plan, int width, int height,
                           int lanes) {
  if (plan.bounces == 0) return 0;
  const std::uint64_t stride = (width + lanes - 1) / lanes * lanes;
  const std::uint64_t n = static_cast<std::uint64_t>(width) * height;
  const bool albedo_map =
      spec.scene && spec.scene->interreflection && spec.scene->interreflection->albedo_map;
  return 5 * stride * height * sizeof(float) + (plan.bounce_c ? 3 : 0) * n * sizeof(float) +
         (plan.bounce_ao ? 1 : 0) * n * sizeof(float) + (albedo_map ? n : 1) * sizeof(float) +
         sizeof(HbDirection) * static_cast<std::uint64_t>(spec.horizon.directions);
}

// The largest of them: the sums, or a bounce-0 map kept as the base.
std::uint64_t largest_bounce_buffer(const Plan& plan, int width, int height, int lanes) {
  if (plan.bounces == 0) return 0;
  const std::uint64_t stride = (width + lanes - 1) / lanes * lanes;
  const std::uint64_t n = static_cast<std::uint64_t>(width) * height;
  return std::max(5 * stride * height * sizeof(float), (plan.bounce_c ? 3 : 1) * n * sizeof(float));
}

// The time on the reference machine, scaled by device_speed: e.seconds and e.horizon_seconds.
void estimate_seconds(const BakeSpec& spec, const Plan& plan, int width, int height,
                      double device_speed, CostEstimate& e) {
  const double texels = static_cast<double>(width) * height;
  const HorizonSettings& h = spec.horizon;
  const Coefficients& k = kReference;
  const HorizonAlgorithm& algorithm = horizon_algorithm(h.algorithm);
  const double dirs =
      (plan.horizon_integrate ? h.directions : 0) + (plan.horizon_map ? h.map_azimuths : 0);
  e.horizon_seconds = texels * dirs * algorithm.seconds_per_texel_direction(spec, width, height);
  double surface_seconds = 0.0;  // maps with their own kernel (maps.hpp SurfaceKernel)
  for (MapKind m : plan.surface_maps) {
    const SurfaceKernel& sk = *map_info(m).surface;
    surface_seconds += texels * sk.samples_per_texel(spec) * sk.seconds_per_texel;
  }
  e.seconds = k.fixed +
              (plan.normals || plan.horizon_map || !plan.surface_maps.empty() ? texels * k.per_texel
                                                                              : 0.0) +
              e.horizon_seconds + surface_seconds + bounce_seconds(spec, plan, width, height);
  e.seconds *= device_speed;
  e.horizon_seconds *= device_speed;
}

// The output maps' bytes (n texels each), summed by where they live.
struct OutputBytes {
  std::uint64_t outputs = 0;         // every map
  std::uint64_t largest = 0;         // the largest map
  std::uint64_t device_maps = 0;     // the maps finalize and the horizon map write on the device
  std::uint64_t surface = 0;         // the host-side maps (surface maps, shadow)
  std::uint64_t surface_device = 0;  // the largest surface map's own device buffer
};

OutputBytes output_bytes(const BakeSpec& spec, std::uint64_t n) {
  OutputBytes o;
  for (MapKind m : spec.outputs) {
    const MapDescriptor& d = map_info(m);
    const std::uint64_t bytes = n * sizeof(float) * d.channels(spec).size();
    o.outputs += bytes;
    o.largest = std::max(o.largest, bytes);
    if (d.source == MapSource::finalize || m == MapKind::horizon) o.device_maps += bytes;
    if (d.source == MapSource::surface || m == MapKind::shadow) o.surface += bytes;  // host-side
    // A surface map is computed into a device buffer of its own, read back at once.
    if (d.source == MapSource::surface) o.surface_device = std::max(o.surface_device, bytes);
  }
  return o;
}

// Memory: the engine's buffers (engine.cpp, DeviceBake), O(texels x outputs), by phase: each
// buffer lives only as long as a later stage reads it (the pass until the horizons are done,
// the accumulators until finalize, every map's device copy until it is read back).
void estimate_memory(const BakeSpec& spec, const Plan& plan, int width, int height, int lanes,
                     CostEstimate& e) {
  const HorizonSettings& h = spec.horizon;
  const HorizonAlgorithm& algorithm = horizon_algorithm(h.algorithm);
  const std::uint64_t n = static_cast<std::uint64_t>(width) * height;
  const std::uint64_t stride = (width + lanes - 1) / lanes * lanes;
  const std::uint64_t plane = stride * height * sizeof(float);
  const std::uint64_t guard = lanes + 1;
  const std::uint64_t heights = (width + 2 * guard) * height * sizeof(float);
  const std::uint64_t field = n * sizeof(float), texel_heights = n * sizeof(float);
  const OutputBytes o = output_bytes(spec, n);
  if (h.algorithm == Algorithm::exact) {
    e.device_bytes = 0;
    e.host_bytes = field + texel_heights + o.outputs * 2;  // every map produced, wanted ones kept
    e.process_bytes = e.host_bytes;
    return;
  }
  // Held from the upload until readback: the padded heights, the normals, and up to 16 four-byte
  // placeholders bound where a kernel argument is unused (an unwanted map or accumulator).
  const std::uint64_t common = heights + (plan.normals ? 3 * plane : 0) + 4 * 16;
  std::uint64_t acc = 0;
  for (Accumulator a : plan.accumulators) acc += accumulator_info(a).planes * plane;
  // The scene's bands per direction live beside the accumulators; without a scene projection
  // one placeholder band is bound.
  acc += sizeof(HbSceneBand) * (plan.accumulates(Accumulator::scene_c)
                                    ? static_cast<std::uint64_t>(h.directions) * HB_SCENE_BANDS
                                    : 1);
  const std::uint64_t pass = algorithm.device_bytes(spec, plan, width, height, lanes);
  const std::uint64_t pass_map = algorithm.map_device_bytes(spec, plan, width, height, lanes);
  const std::uint64_t shadow_scratch = plan.light_shadows ? n * sizeof(float) : 0;
  const std::uint64_t horizon_map = plan.horizon_map ? n * sizeof(float) * h.map_azimuths : 0;
  const std::uint64_t bounce = bounce_bytes(spec, plan, width, height, lanes);
  // Device: the horizons (the pass, the accumulators, the horizon map being written), finalize
  // (accumulators and every map), the bounces (the maps and their scratch).
  const std::uint64_t d_horizons =
      common + acc + std::max(pass + o.surface_device, pass_map + horizon_map + shadow_scratch);
  const std::uint64_t d_finalize = common + acc + o.device_maps;
  const std::uint64_t d_bounce = common + o.device_maps + bounce;
  // The upload: the dense heights (one transfer) beside their padded layout (layout.cl), before
  // any plane exists.
  const std::uint64_t d_upload = heights + n * sizeof(float);
  e.device_bytes = std::max({d_upload, d_horizons, d_finalize, d_bounce});
  std::uint64_t widest_accumulator = 0;
  for (Accumulator a : plan.accumulators)
    widest_accumulator = std::max<std::uint64_t>(widest_accumulator, accumulator_info(a).planes);
  e.largest_buffer_bytes =
      std::max({n * sizeof(float), heights, plan.normals ? plane : 0, widest_accumulator * plane,
                algorithm.largest_buffer(spec, plan, width, height, lanes), horizon_map, o.largest,
                shadow_scratch, largest_bounce_buffer(plan, width, height, lanes)});
  // Host: the caller's field all along, the texel heights until finalize; before the kernels run
  // the pass's host-built tables (freed once uploaded); the maps read back, one map's device and
  // host copies at once at most.
  const std::uint64_t staging = algorithm.host_bytes(spec, plan, width, height, lanes);
  // light_shadows reads each light's horizon sines into the host before the shadow map.
  const std::uint64_t h_horizons = field + texel_heights + o.surface + shadow_scratch;
  e.host_bytes = std::max({field + texel_heights + staging, h_horizons, field + o.outputs});
  // The process on a CPU device (buffers in host memory): the largest phase, both sides.
  e.process_bytes = std::max({field + texel_heights + d_upload,
                              field + texel_heights + staging + common + acc + pass,
                              h_horizons + d_horizons, field + o.surface + d_finalize,
                              field + o.surface + d_bounce, field + o.outputs + o.largest});
}

}  // namespace

CostEstimate estimate_cost(const BakeSpec& spec, const Plan& plan, int width, int height, int lanes,
                           double device_speed) {
  CostEstimate e;
  estimate_seconds(spec, plan, width, height, device_speed, e);
  estimate_memory(spec, plan, width, height, lanes, e);
  e.runtime_bytes = kReference.runtime_bytes;
  return e;
}

std::vector<StageCost> stage_costs(const BakeSpec& spec, const Plan& plan, int width, int height,
                                   int lanes) {
  const CostEstimate e = estimate_cost(spec, plan, width, height, lanes);
  const double texels = static_cast<double>(width) * height;
  const HorizonSettings& h = spec.horizon;
  const HorizonAlgorithm& algorithm = horizon_algorithm(h.algorithm);
  const double per_direction = texels * algorithm.seconds_per_texel_direction(spec, width, height);
  const std::uint64_t stride = (width + lanes - 1) / lanes * lanes;
  const std::uint64_t plane = stride * height * sizeof(float);
  const std::uint64_t n = static_cast<std::uint64_t>(width) * height;
  // The per-texel work (upload, normals, finalize, readback) in equal shares, as estimate_cost
  // charges it in one term.
  const bool per_texel = plan.normals || plan.horizon_map || !plan.surface_maps.empty();
  const double share = per_texel ? texels * kReference.per_texel / 4 : 0.0;
  std::uint64_t accumulators = 0;
  for (Accumulator a : plan.accumulators) accumulators += accumulator_info(a).planes * plane;
  std::vector<StageCost> out;
  for (const std::string& stage : plan.stages) {
    StageCost c{stage};
    if (stage == "reference") {
      c.seconds = e.seconds;
    } else if (stage == "upload") {
      c.seconds = share;
      c.bytes = (width + 2 * (lanes + 1)) * static_cast<std::uint64_t>(height) * sizeof(float);
    } else if (stage == "build") {
      c.seconds = kReference.fixed;
    } else if (stage == "normals") {
      c.seconds = share;
      c.bytes = 3 * plane;
    } else if (stage == "horizon_integrate") {
      c.seconds = per_direction * h.directions;
      c.bytes = accumulators + algorithm.device_bytes(spec, plan, width, height, lanes);
    } else if (stage == "horizon_map") {
      c.seconds = per_direction * h.map_azimuths;
      c.bytes = n * sizeof(float) * static_cast<std::uint64_t>(h.map_azimuths);
    } else if (stage == "finalize") {
      c.seconds = share;
      for (MapKind m : spec.outputs)
        if (map_info(m).source == MapSource::finalize)
          c.bytes += n * sizeof(float) * map_info(m).channels(spec).size();
    } else if (stage == "bounce") {
      c.seconds = bounce_seconds(spec, plan, width, height);
      c.bytes = bounce_bytes(spec, plan, width, height, lanes);
    } else if (stage == "readback") {
      c.seconds = plan.normals ? share : 3 * share;  // without normals and finalize: their shares
    } else if (const MapDescriptor* m = find_map(stage); m && m->surface) {
      c.seconds = texels * m->surface->samples_per_texel(spec) * m->surface->seconds_per_texel;
      c.bytes = n * sizeof(float) * m->channels(spec).size();
    }
    out.push_back(c);
  }
  return out;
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
