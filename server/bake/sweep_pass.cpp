// The sweep (horizon.algorithm "sweep", every preset's): exact horizons at unlimited range by a
// line sweep (Timonen & Westerholm 2010; horizon_sweep.cl): per azimuth, parallel lines across the
// map, LANES adjacent lines per work-item, an upper convex hull per line. Directions are swept
// in batches of slot planes (memory O(texels x batch), never O(texels x directions)), each batch
// integrated in row bands; wrap lines are pre-rolled by the early-exit bound.
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>

#include "bake/device_layout.hpp"
#include "bake/horizon_pass.hpp"
#include "bake/kernel_set.hpp"
#include "bake/program_variants.hpp"
#include "bake/work_groups.hpp"

namespace hbake {
namespace {

// Wrap: each line is pre-rolled until the early-exit bound proves its first output sample
// exact, and by at least this many samples (later samples see farther still). Measured on the
// test maps: 0 -> 64 changes rms |dc| by 4 %, one full period by 2 % more at 20 % more time.
constexpr int kMinPreroll = 64;

// Fitted to bench/accuracy.sh: per texel x direction (sweep, pre-roll and integration), growing
// with the map's size (the walk reads whole lines: caches) as (size / 512)^0.5.
constexpr double kSecondsWrap = 7.6e-9, kSecondsClamp = 6.0e-9, kSizeExponent = 0.5;

// Buffer sizes of the sweep for a map.
struct Sizing {
  int preroll_cap = 0;                 // wrap: most pre-roll samples per line
  int stack_cap = HB_SWEEP_STACK_CAP;  // hull entries per line (a ring beyond)
  int stack_lines = 1;                 // lines per launch
  int batch = 1;                       // directions swept per integration launch
  HbSlotLayout slots{};
  std::uint64_t pair_bytes = 0, slot_bytes = 0, stack_bytes = 0;  // one direction's, a batch's
};

// Wrap: pre-roll at most two tile lengths (the march's full range); a bounded hull scratch
// (work_groups.hpp sweep_scratch_bytes) and launches of its lines; directions batched per
// integration launch.
Sizing sizing(int width, int height, int lanes, int directions, int batch_option,
              std::size_t scratch_bytes) {
  Sizing s;
  const int longest = std::max(width, height);
  s.preroll_cap = 2 * longest;
  // Lines per launch: no more than a direction has (width + height), within the scratch.
  const std::int64_t lines = (width + height + lanes - 1) / lanes * lanes;
  const auto fit = static_cast<std::int64_t>(scratch_bytes / (8 * std::size_t{HB_SWEEP_STACK_CAP}));
  s.stack_lines = static_cast<int>(std::clamp<std::int64_t>(fit / lanes * lanes, lanes, lines));
  // Whole groups of HB_DIR_GROUP directions (integrate.cl: sums are added per group), so the
  // batch never changes a bit of the result; the last batch may end with a partial group.
  const int groups =
      ((batch_option > 0 ? batch_option : HB_DIR_GROUP) + HB_DIR_GROUP - 1) / HB_DIR_GROUP;
  s.batch = std::clamp(groups * HB_DIR_GROUP, 1, std::max(1, directions));
  const int stride = (width + lanes - 1) / lanes * lanes;
  s.slots.stride = stride + 1;
  s.slots.plane = s.slots.stride * (height + 1);
  // Two planes per direction: the horizon point's height and its distance along the line.
  s.pair_bytes = static_cast<std::uint64_t>(s.slots.plane) * 2 * sizeof(float);
  s.slot_bytes = s.pair_bytes * s.batch;
  s.stack_bytes = static_cast<std::uint64_t>(s.stack_cap) * (s.stack_lines + lanes) * 8;
  return s;
}

}  // namespace

cl::Buffer sweep_strips(PassContext& ctx, const std::string& options, bool transposed) {
  const HbGrid& g = ctx.grid;
  const HbGrid b = transposed ? layout::transposed(g) : g;
  const std::size_t width =
      static_cast<std::size_t>((b.padded_stride + ctx.lanes - 1) / ctx.lanes) * 2 *
      static_cast<std::size_t>(ctx.lanes);
  cl::Buffer out = ctx.create(layout::column_strip_bytes(b.padded_stride, b.height, ctx.lanes));
  if (!transposed) {
    auto k = kernels::build<kernels::ColumnStrips>(ctx.device, kernels::kColumnStrips, options);
    launch_texels(ctx, k.bind(g, ctx.heights, out), {width, static_cast<std::size_t>(g.height)},
                  false);
  } else {
    const std::vector<int> rows =
        layout::source_columns(b.padded_stride, g.guard, g.height, g.wrap != 0);
    cl::Buffer source = ctx.create(rows.size() * sizeof(int));
    ctx.device.write(source, rows.data(), rows.size() * sizeof(int));
    auto k = kernels::build<kernels::ColumnStripsTransposed>(
        ctx.device, kernels::kColumnStripsTransposed, options);
    launch_texels(ctx, k.bind(g, source, ctx.heights, out),
                  {static_cast<std::size_t>(g.width), width}, false);
    ctx.device.finish();  // before the table goes
  }
  return out;
}

namespace {

class SweepPass final : public HorizonPass {
 public:
  void prepare(PassContext& ctx, const std::string& options) override {
    const HbGrid& g = ctx.grid;
    z_ = sizing(g.width, g.height, ctx.lanes, ctx.spec.horizon.directions, ctx.options.sweep_batch,
                sweep_scratch_bytes(ctx.launch));
    // The walk frames in column strips: the map, and its transpose for shallow azimuths.
    grid_t_ = layout::transposed(g);
    strips_ = sweep_strips(ctx, options, false);
    strips_t_ = sweep_strips(ctx, options, true);
    grid_t_.h_max = g.h_max;
    allocate_slots(ctx, ctx.plan.horizon_integrate ? z_.batch : 1);
    stack_ = ctx.create(z_.stack_bytes);
    const std::string sweep_options = sweep_program_options(options, ctx.options.sweep_sampling);
    sweep_ =
        kernels::build<kernels::SweepHorizons>(ctx.device, kernels::kSweepHorizons, sweep_options);
    if (ctx.plan.horizon_integrate)
      integrate_ = kernels::build<kernels::SweepIntegrate>(ctx.device, kernels::kSweepIntegrate,
                                                           sweep_options);
    if (ctx.plan.horizon_map || ctx.plan.light_shadows)
      map_ = kernels::build<kernels::SweepHorizonMap>(ctx.device, kernels::kSweepHorizonMap,
                                                      sweep_options);
  }

  void integrate(PassContext& ctx) override {
    const int directions = ctx.spec.horizon.directions;
    const auto table = layout::sweep_directions(directions, 0.5);
    std::vector<HbSweepDirection> dirs;
    for (const auto& d : table) dirs.push_back(d.dir);
    cl::Buffer d_dirs = ctx.create(dirs.size() * sizeof(HbSweepDirection));
    ctx.device.write(d_dirs, dirs.data(), dirs.size() * sizeof(HbSweepDirection));
    // Row bands of about 16 M texel-directions per integration launch.
    const int h = ctx.grid.height;
    std::optional<cl::Event> previous;
    for (int d0 = 0; d0 < directions; d0 += z_.batch) {
      const int d1 = std::min(directions, d0 + z_.batch);
      for (int d = d0; d < d1; ++d) sweep(ctx, table[static_cast<std::size_t>(d)], d - d0);
      const int band = static_cast<int>(
          std::clamp<std::int64_t>(16'000'000 / (std::int64_t{ctx.grid.width} * (d1 - d0)), 1, h));
      cl::Event last;
      for (int r0 = 0; r0 < h; r0 += band) {
        ctx.check_cancel();
        HbMarchChunk chunk{};
        chunk.row_begin = r0;
        chunk.rows = band;
        chunk.dir_begin = d0;
        chunk.dir_end = d1;
        cl::Kernel& k = integrate_.bind(ctx.grid, chunk, z_.slots, d_dirs, slots_, ctx.heights,
                                        ctx.nx, ctx.ny, ctx.nz, ctx.acc[0], ctx.acc[1], ctx.acc[2],
                                        ctx.acc[3], ctx.acc[4], ctx.scene_bands);
        last = launch_texels(
            ctx, k,
            {static_cast<std::size_t>(ctx.grid.stride / ctx.lanes), static_cast<std::size_t>(band)},
            true);
        ++ctx.chunks;
      }
      // One batch in flight behind the one being enqueued: progress and cancel stay current.
      if (previous) previous->wait();
      previous = last;
      ctx.progress(d0, "horizon_integrate");
    }
    // What follows sweeps one azimuth at a time: the batch's slot planes go before the horizon
    // map is allocated beside them (3 of 4 pairs: 384 MiB at 4096²).
    if (ctx.plan.horizon_map || ctx.plan.light_shadows) allocate_slots(ctx, 1);
  }

  void horizon_map(PassContext& ctx, cl::Buffer& out, int azimuths) override {
    map_into(ctx, out, azimuths, 0.0, false, "horizon_map");
  }

  void horizon_toward(PassContext& ctx, cl::Buffer& out, double azimuth) override {
    // One azimuth at 2 pi (0 + phase) / 1.
    map_into(ctx, out, 1, azimuth / (2.0 * std::numbers::pi), false, "shadow");
  }

  // raw: tan(theta_h) instead of sin, azimuths 2 pi (j + phase) / K.
  void map_into(PassContext& ctx, cl::Buffer& out, int azimuths, double phase, bool raw,
                const std::string& stage) {
    const auto table = layout::sweep_directions(azimuths, phase);
    if (slot_pairs_ > 1) allocate_slots(ctx, 1);  // one azimuth at a time
    const std::array<std::size_t, 2> range = {static_cast<std::size_t>(ctx.grid.stride / ctx.lanes),
                                              static_cast<std::size_t>(ctx.grid.height)};
    for (int j = 0; j < azimuths; ++j) {
      ctx.check_cancel();
      const layout::SweepDirection& d = table[static_cast<std::size_t>(j)];
      sweep(ctx, d, 0);
      launch_texels(
          ctx,
          map_.bind(ctx.grid, z_.slots, d.dir, j, azimuths, raw ? 1 : 0, slots_, ctx.heights, out),
          range, true)
          .wait();
      ++ctx.chunks;
      ctx.progress(j + 1, stage);
    }
  }

 private:
  // Slot planes for `pairs` directions (a height and a distance plane each), zeroed; the old
  // ones are released first, once the kernels reading them are done.
  void allocate_slots(PassContext& ctx, int pairs) {
    if (slots_.bytes() > 0) ctx.device.finish();
    slots_ = cl::Buffer{};
    slots_ = ctx.create(z_.pair_bytes * static_cast<std::uint64_t>(pairs));
    zero_buffer(ctx, slots_);
    slot_pairs_ = pairs;
  }

  // Sweeps one azimuth into slot plane `plane`, in launches of stack_lines lines.
  void sweep(PassContext& ctx, const layout::SweepDirection& d, int plane) {
    const HbGrid& b = d.dir.transposed ? grid_t_ : ctx.grid;
    const cl::Buffer& strips = d.dir.transposed ? strips_t_ : strips_;
    const layout::LineRange lines = layout::sweep_lines(b, d.dir);
    for (int j0 = lines.begin; j0 < lines.end; j0 += z_.stack_lines) {
      ctx.check_cancel();
      HbSweepChunk ch{};
      ch.line_begin = j0;
      ch.line_end = std::min(lines.end, j0 + z_.stack_lines);
      ch.walk_sign = d.walk_sign;
      ch.preroll_cap = z_.preroll_cap;
      ch.preroll_min = kMinPreroll;
      ch.step_length = d.step_length;
      ch.stack_lines = z_.stack_lines;
      ch.slot_pair = plane;
      const int count = ch.line_end - ch.line_begin;
      cl::Kernel& k = sweep_.bind(b, d.dir, ch, z_.slots, strips, stack_, slots_);
      const LaunchShape shape =
          sweep_launch(ctx.launch, static_cast<std::size_t>((count + ctx.lanes - 1) / ctx.lanes),
                       k.group_multiple(), k.max_group_size());
      ctx.device.launch(k, shape.global, shape.local);
      ++ctx.chunks;
    }
  }

  Sizing z_;
  HbGrid grid_t_{};
  cl::Buffer strips_, strips_t_, slots_, stack_;
  int slot_pairs_ = 0;
  kernels::SweepHorizons sweep_;
  kernels::SweepIntegrate integrate_;
  kernels::SweepHorizonMap map_;
};

double sweep_seconds(const BakeSpec& spec, int width, int height) {
  return (spec.borders == Borders::wrap ? kSecondsWrap : kSecondsClamp) *
         std::pow(std::max(width, height) / 512.0, kSizeExponent);
}

// The pass's device buffers: both walk frames' strips, the hull scratch, and the slot planes of a
// batch while integrating (one direction's when there is no integration, or once it is done:
// `mapping`), with the integration's direction table.
std::uint64_t sweep_phase_bytes(const BakeSpec& spec, const Plan& plan, int width, int height,
                                int lanes, bool mapping) {
  if (!plan.horizon_integrate && !plan.horizon_map && !plan.light_shadows) return 0;
  const HbGrid g = layout::make_grid(width, height, lanes, spec.borders == Borders::wrap);
  const HbGrid t = layout::transposed(g);
  // The CPU's scratch: the model prices the reference machine (a GPU holds up to 240 MiB more).
  const Sizing z = sizing(width, height, lanes, spec.horizon.directions, 0, kCpuSweepScratchBytes);
  const bool batch = plan.horizon_integrate && !mapping;
  return layout::column_strip_bytes(g.padded_stride, g.height, lanes) +
         layout::column_strip_bytes(t.padded_stride, t.height, lanes) +
         (batch ? z.slot_bytes : z.pair_bytes) + z.stack_bytes +
         sizeof(HbSweepDirection) *
             static_cast<std::uint64_t>(plan.horizon_integrate ? spec.horizon.directions : 0);
}

std::uint64_t sweep_bytes(const BakeSpec& spec, const Plan& plan, int width, int height,
                          int lanes) {
  return sweep_phase_bytes(spec, plan, width, height, lanes, false);
}

std::uint64_t sweep_map_bytes(const BakeSpec& spec, const Plan& plan, int width, int height,
                              int lanes) {
  return sweep_phase_bytes(spec, plan, width, height, lanes, true);
}

// Its largest buffer: a frame's strips, the slot planes (a batch's while integrating), the hull
// scratch, or the transposed frame's source rows.
std::uint64_t sweep_largest_buffer(const BakeSpec& spec, const Plan& plan, int width, int height,
                                   int lanes) {
  if (!plan.horizon_integrate && !plan.horizon_map && !plan.light_shadows) return 0;
  const HbGrid g = layout::make_grid(width, height, lanes, spec.borders == Borders::wrap);
  const HbGrid t = layout::transposed(g);
  const Sizing z = sizing(width, height, lanes, spec.horizon.directions, 0, kCpuSweepScratchBytes);
  return std::max({layout::column_strip_bytes(g.padded_stride, g.height, lanes),
                   layout::column_strip_bytes(t.padded_stride, t.height, lanes),
                   plan.horizon_integrate ? z.slot_bytes : z.pair_bytes, z.pair_bytes,
                   z.stack_bytes, static_cast<std::uint64_t>(t.padded_stride) * sizeof(int)});
}

// prepare(): the strips are laid out on the device (layout.cl); the host builds only the
// transposed frame's table of source rows.
std::uint64_t sweep_host_bytes(const BakeSpec& spec, const Plan& plan, int width, int height,
                               int lanes) {
  if (!plan.horizon_integrate && !plan.horizon_map && !plan.light_shadows) return 0;
  const HbGrid g = layout::make_grid(width, height, lanes, spec.borders == Borders::wrap);
  return static_cast<std::uint64_t>(layout::transposed(g).padded_stride) * sizeof(int);
}

}  // namespace

std::unique_ptr<HorizonPass> make_sweep_pass() {
  return std::make_unique<SweepPass>();
}

void sweep_slopes_into(PassContext& ctx, const std::string& options, cl::Buffer& out, int azimuths,
                       double phase) {
  SweepPass pass;
  pass.prepare(ctx, options);
  pass.map_into(ctx, out, azimuths, phase, true, "horizon_map");
}

const HorizonAlgorithm& sweep_algorithm() {
  static const HorizonAlgorithm a{Algorithm::sweep, sweep_seconds,        sweep_bytes,
                                  sweep_map_bytes,  sweep_largest_buffer, sweep_host_bytes,
                                  make_sweep_pass};
  return a;
}

}  // namespace hbake
