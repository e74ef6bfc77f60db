// The march (horizon.algorithm "march"): a ray march per texel and direction with exact early
// exit (horizon_march.cl), fused with the slice integration so horizons live in registers only
// (march_integrate.cl). Launches are row bands x direction groups of about chunk_samples march
// samples, with a constant global shape so PoCL never re-specialises a kernel; two chunks stay in
// flight and the cancel token is checked before each enqueue.
#include <algorithm>
#include <cmath>
#include <deque>
#include <numbers>
#include <optional>

#include "bake/device_layout.hpp"
#include "bake/horizon_pass.hpp"
#include "bake/kernel_set.hpp"
#include "bake/march_schedule.hpp"
#include "bake/rnm_basis.hpp"
#include "bake/search_bound.hpp"

namespace hbake {
namespace {

// Fitted to bench/accuracy.sh: per texel x direction x march step (early exits included, as on
// the benchmark terrain), growing slowly with the map's size (caches) as (size / 512)^0.1.
constexpr double kSampleWrap = 4.6e-10, kSampleClamp = 3.5e-10, kSizeExponent = 0.1;

std::optional<double> radius_texels(const BakeSpec& spec, int width) {
  if (!spec.horizon.max_distance) return std::nullopt;
  return *spec.horizon.max_distance * width;
}

class MarchPass final : public HorizonPass {
 public:
  void prepare(PassContext& ctx, const std::string& options) override {
    if (ctx.plan.horizon_integrate)
      integrate_ =
          kernels::build<kernels::MarchIntegrate>(ctx.device, kernels::kMarchIntegrate, options);
    if (ctx.plan.horizon_map || ctx.plan.light_shadows)
      map_ =
          kernels::build<kernels::MarchHorizonMap>(ctx.device, kernels::kMarchHorizonMap, options);
  }

  void integrate(PassContext& ctx) override {
    const int d = ctx.spec.horizon.directions;
    cl::Buffer dirs = upload_march_directions(ctx, d, 0.5);
    // METHOD 9 bounded search: each texel's own bound from the max-pyramid (search_bound.hpp).
    const bool bounded = ctx.plan.search_slope > -INFINITY && ctx.options.local_search_bound;
    cl::Buffer limits = ctx.create(
        bounded ? static_cast<std::size_t>(ctx.grid.stride) * ctx.grid.height * sizeof(float) : 4);
    if (bounded) {
      const std::vector<float> dense =
          local_search_limits(ctx.texel_heights, ctx.grid.width, ctx.grid.height,
                              ctx.grid.wrap != 0, ctx.plan.search_slope);
      const std::vector<float> planar = layout::planar(dense, 1, 0, ctx.grid);
      ctx.device.write(limits, planar.data(), planar.size() * sizeof(float));
    }
    run_march_chunks(ctx, d, "horizon_integrate", [&](HbMarchChunk chunk) -> cl::Kernel& {
      chunk.bounded = bounded ? 1 : 0;
      return integrate_.bind(ctx.grid, chunk, dirs, ctx.heights, limits, ctx.nx, ctx.ny, ctx.nz,
                             ctx.acc[0], ctx.acc[1], ctx.acc[2], ctx.acc[3], ctx.acc[4],
                             ctx.scene_bands);
    });
  }

  void horizon_map(PassContext& ctx, cl::Buffer& out, int azimuths) override {
    cl::Buffer dirs = upload_march_directions(ctx, azimuths, 0.0);
    run_march_chunks(ctx, azimuths, "horizon_map", [&](HbMarchChunk chunk) -> cl::Kernel& {
      chunk.out_channels = azimuths;
      return map_.bind(ctx.grid, chunk, dirs, ctx.heights, out);
    });
  }

  void horizon_toward(PassContext& ctx, cl::Buffer& out, double azimuth) override {
    // One direction at 2 pi (0 + phase) / 1 = azimuth.
    cl::Buffer dirs = upload_march_directions(ctx, 1, azimuth / (2.0 * std::numbers::pi));
    run_march_chunks(ctx, 1, "shadow", [&](HbMarchChunk chunk) -> cl::Kernel& {
      chunk.out_channels = 1;
      return map_.bind(ctx.grid, chunk, dirs, ctx.heights, out);
    });
  }

 private:
  kernels::MarchIntegrate integrate_;
  kernels::MarchHorizonMap map_;
};

double march_seconds(const BakeSpec& spec, int width, int height) {
  const double scale = std::max(width, height) / 512.0;
  return (spec.borders == Borders::wrap ? kSampleWrap : kSampleClamp) * spec.horizon.steps *
         std::pow(scale, kSizeExponent);
}

std::uint64_t march_bytes(const BakeSpec& spec, const Plan& plan, int width, int height,
                          int lanes) {
  // Direction tables (horizons live in registers) and, with a bounded search, one plane of
  // per-texel limits (else its 4-byte placeholder).
  const std::uint64_t stride = (static_cast<std::uint64_t>(width) + lanes - 1) / lanes * lanes;
  const std::uint64_t limits = !plan.horizon_integrate         ? 0
                               : plan.search_slope > -INFINITY ? stride * height * sizeof(float)
                                                               : 4;
  return limits + sizeof(HbDirection) * static_cast<std::uint64_t>(
                                            (plan.horizon_integrate ? spec.horizon.directions : 0) +
                                            (plan.horizon_map ? spec.horizon.map_azimuths : 0) +
                                            (plan.light_shadows ? 1 : 0));
}

// Its largest buffer: the per-texel limits of a bounded search, or a direction table.
std::uint64_t march_largest_buffer(const BakeSpec& spec, const Plan& plan, int width, int height,
                                   int lanes) {
  const std::uint64_t stride = (static_cast<std::uint64_t>(width) + lanes - 1) / lanes * lanes;
  const std::uint64_t limits =
      plan.horizon_integrate && plan.search_slope > -INFINITY ? stride * height * sizeof(float) : 4;
  const int most_directions =
      std::max({plan.horizon_integrate ? spec.horizon.directions : 0,
                plan.horizon_map ? spec.horizon.map_azimuths : 0, plan.light_shadows ? 1 : 0});
  return std::max<std::uint64_t>(limits,
                                 sizeof(HbDirection) * static_cast<std::uint64_t>(most_directions));
}

}  // namespace

cl::Buffer upload_march_directions(PassContext& ctx, int count, double phase, int steps) {
  const auto dirs = march_directions(count, phase, ctx.grid.width, ctx.grid.height,
                                     ctx.spec.borders, radius_texels(ctx.spec, ctx.grid.width),
                                     steps > 0 ? steps : ctx.spec.horizon.steps);
  cl::Buffer b = ctx.create(dirs.size() * sizeof(HbDirection));
  ctx.device.write(b, dirs.data(), dirs.size() * sizeof(HbDirection));
  return b;
}

// Whole direction groups per launch: the accumulation order, hence every bit of the result,
// does not depend on the chunk size (HB_DIR_GROUP, integrate.cl).
void run_march_chunks(PassContext& ctx, int directions, const std::string& stage,
                      const std::function<cl::Kernel&(const HbMarchChunk&)>& bind,
                      int march_steps) {
  const int h = ctx.grid.height, steps = march_steps > 0 ? march_steps : ctx.spec.horizon.steps;
  const std::int64_t row_cost = std::int64_t{ctx.grid.width} * steps;
  const std::int64_t samples = ctx.options.chunk_samples;
  const int dir_batch = static_cast<int>(std::min<std::int64_t>(
      directions,
      std::max<std::int64_t>(HB_DIR_GROUP, samples / row_cost / HB_DIR_GROUP * HB_DIR_GROUP)));
  const int band =
      static_cast<int>(std::clamp<std::int64_t>(samples / (row_cost * dir_batch), 1, h));
  const bool start_at_zero = ctx.spec.borders == Borders::wrap && !ctx.spec.horizon.max_distance;
  std::deque<std::pair<cl::Event, double>> in_flight;
  auto retire = [&] {
    in_flight.front().first.wait();
    ctx.progress(in_flight.front().second, stage);
    in_flight.pop_front();
  };
  const std::int64_t total_chunks =
      ((h + band - 1) / band) * std::int64_t{(directions + dir_batch - 1) / dir_batch};
  std::int64_t launched = 0;
  for (int d0 = 0; d0 < directions; d0 += dir_batch) {
    for (int r0 = 0; r0 < h; r0 += band) {
      ctx.check_cancel();
      HbMarchChunk chunk{};
      chunk.row_begin = r0;
      chunk.rows = band;
      chunk.dir_begin = d0;
      chunk.dir_end = std::min(directions, d0 + dir_batch);
      chunk.steps = steps;
      chunk.start_at_zero = start_at_zero ? 1 : 0;
      cl::Event ev = launch_texels(
          ctx, bind(chunk),
          {static_cast<std::size_t>(ctx.grid.stride / ctx.lanes), static_cast<std::size_t>(band)},
          true);
      ++launched;
      ++ctx.chunks;
      in_flight.emplace_back(ev, directions * static_cast<double>(launched) / total_chunks);
      if (in_flight.size() > 2) retire();
    }
  }
  while (!in_flight.empty()) retire();
}

std::unique_ptr<HorizonPass> make_march_pass() {
  return std::make_unique<MarchPass>();
}

const HorizonAlgorithm& march_algorithm() {
  // Its tables and the bounded search's limits are built on the host, then uploaded.
  static const HorizonAlgorithm a{Algorithm::march,     march_seconds, march_bytes,    march_bytes,
                                  march_largest_buffer, march_bytes,   make_march_pass};
  return a;
}

}  // namespace hbake
