#include "bake/engine.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <numbers>
#include <optional>
#include <thread>

#include "bake/cost_model.hpp"
#include "bake/height_check.hpp"
#include "bake/maps.hpp"
#include "bake/march_schedule.hpp"
#include "bake/reference.hpp"
#include "bake/rnm_basis.hpp"
#include "cl/kernel_source.hpp"
#include "common/error.hpp"
#include "shared/hbake_params.h"

namespace hbake {

static_assert(sizeof(HbGrid) == 32 && sizeof(HbMarchChunk) == 32 && sizeof(HbDirection) == 16 &&
              sizeof(HbFinalize) == 16 && sizeof(HbSweepDirection) == 16 &&
              sizeof(HbSweepChunk) == 32 && sizeof(HbSlotLayout) == 16 &&
              sizeof(HbRnmFinalize) == 16 && sizeof(HbSurfaceParams) == 64);

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void check_cancel(const CancelToken* cancel) {
  if (cancel && cancel->canceled()) throw Error(ErrorCode::canceled, "bake canceled");
}

std::optional<double> radius_texels(const BakeSpec& spec, int width) {
  if (!spec.horizon.max_distance) return std::nullopt;
  return *spec.horizon.max_distance * width;
}

// Maps in the order the spec lists them, taken from the ones a path produced.
std::vector<MapImage> in_spec_order(const BakeSpec& spec, std::vector<MapImage> produced) {
  std::vector<MapImage> out;
  for (MapKind k : spec.outputs)
    for (auto& m : produced)
      if (m.name == map_name(k)) out.push_back(std::move(m));
  return out;
}

// Row-by-row progress that also checks the cancel token, shared by worker threads.
struct RowCounter {
  std::atomic<int> next{0};
  std::atomic<int> done{0};
};

// The exact path: METHOD 6's reference quality (exact horizons, double precision) on the CPU.
BakeOutput bake_exact(const HeightField& field, const BakeSpec& spec, const Plan& plan,
                      const ProgressCallback& progress, const CancelToken* cancel) {
  const auto t0 = Clock::now();
  reference::Options opt;
  opt.borders = spec.borders;
  opt.depth = spec.depth;
  opt.directions = spec.horizon.directions;
  opt.max_distance = radius_texels(spec, field.width);
  const int w = field.width, h = field.height, k = spec.horizon.map_azimuths;
  const double ysign = spec.format.normal_y_down ? -1.0 : 1.0;

  // Only the wanted maps are allocated; each texel's reference values fill them.
  std::vector<MapImage> produced;
  auto wanted = [&](MapKind kind) -> MapImage* {
    for (auto& m : produced)
      if (m.name == map_name(kind)) return &m;
    return nullptr;
  };
  for (MapKind kind : spec.outputs) produced.push_back(make_map(kind, spec, w, h));
  MapImage* normal = wanted(MapKind::normal);
  MapImage* c = wanted(MapKind::shadowed_normal);
  MapImage* ao = wanted(MapKind::ao);
  MapImage* bent = wanted(MapKind::bent_normal);
  MapImage* horizon = wanted(MapKind::horizon);
  MapImage* rnm = wanted(MapKind::rnm);

  RowCounter rows;
  std::atomic<bool> stop{false};
  auto put3 = [&](MapImage* m, std::size_t i, const reference::Vec3& v) {
    if (!m) return;
    m->pixels[3 * i] = static_cast<float>(v[0]);
    m->pixels[3 * i + 1] = static_cast<float>(ysign * v[1]);
    m->pixels[3 * i + 2] = static_cast<float>(v[2]);
  };
  // rnm weights: "-Y" swaps w1 and w2 (Valve's b1 in the flipped frame is this frame's b2).
  auto put_rnm = [&](std::size_t i, const reference::Vec3& v) {
    if (!rnm) return;
    rnm->pixels[3 * i] = static_cast<float>(v[0]);
    rnm->pixels[3 * i + 1] = static_cast<float>(ysign > 0 ? v[1] : v[2]);
    rnm->pixels[3 * i + 2] = static_cast<float>(ysign > 0 ? v[2] : v[1]);
  };
  const reference::PreparedMap map(field, opt);  // once: per-texel calls would redo it
  auto worker = [&] {
    for (int row; !stop && (row = rows.next.fetch_add(1)) < h;) {
      for (int col = 0; col < w; ++col) {
        const std::size_t i = static_cast<std::size_t>(row) * w + col;
        if (plan.horizon_integrate) {
          const reference::TexelMaps t = reference::bake_texel(map, col, row);
          put3(normal, i, t.normal);
          put3(c, i, t.shadowed_normal);
          if (ao) ao->pixels[i] = static_cast<float>(t.ao);
          put3(bent, i,
               spec.bent_weighting == BentWeighting::cosine ? t.bent_cosine : t.bent_uniform);
          put_rnm(i, spec.rnm_shadowed ? t.rnm : t.rnm_classic);
        } else if (plan.normals) {
          const reference::Vec3 n = reference::normal_at(map, col, row);
          put3(normal, i, n);
          put_rnm(i, reference::rnm_classic(n));
        }
        for (int j = 0; horizon && j < k; ++j) {
          const double s = reference::horizon_slope(map, col, row, 2.0 * std::numbers::pi * j / k);
          horizon->pixels[i * k + j] =
              static_cast<float>(std::isinf(s) && s < 0 ? -1.0 : s / std::sqrt(1.0 + s * s));
        }
      }
      rows.done.fetch_add(1);
      if (cancel && cancel->canceled()) stop = true;
    }
  };
  const unsigned n = std::max(1u, std::thread::hardware_concurrency());
  {
    std::vector<std::jthread> pool;
    for (unsigned t = 0; t < n; ++t) pool.emplace_back(worker);
    while (rows.done.load() < h && !stop) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (progress) progress({static_cast<double>(rows.done.load()) / h, "reference"});
      if (cancel && cancel->canceled()) stop = true;
    }
  }
  check_cancel(cancel);

  BakeOutput out;
  out.device_id = "cpu-reference";
  out.device_name = "CPU reference (double precision, exact horizons)";
  out.stages.push_back({"reference", seconds_since(t0)});
  // Surface maps: their own double-precision reference (maps.hpp SurfaceKernel).
  for (MapKind kind : plan.surface_maps)
    map_info(kind).surface->reference(field, spec, wanted(kind)->pixels.data());
  out.maps = in_spec_order(spec, std::move(produced));
  return out;
}

// The kernels' build options: lane width, the RNM basis (rnm_basis.hpp), what the integration
// accumulates and which maps finalize.cl writes, all read from the map table.
std::string program_options(int lanes, const Plan& plan, const BakeSpec& spec) {
  std::string o = "-DLANES=" + std::to_string(lanes) + rnm_basis_options();
  for (Accumulator a : plan.accumulators) o += std::string(" ") + accumulator_info(a).option;
  for (MapKind kind : spec.outputs) {
    const MapDescriptor& d = map_info(kind);
    if (d.source == MapSource::finalize) o += std::string(" ") + d.finalize_option(spec);
  }
  return o;
}

// rnm (METHOD 5): per basis vector b_i, 1 / the sum over the D azimuths phi_k = 2 pi (k + 1/2)
// / D of the lobe's whole slice integral above z = 0, the integral of (a cos + b_z sin) cos over
// [max(0, theta_b), pi/2] (a = b_x cos phi + b_y sin phi): the same quadrature as the kernel's
// occluded parts (integrate.cl), so a fully occluded lobe gives exactly 0.
HbRnmFinalize rnm_finalize(int directions, bool shadowed) {
  const double bz = kRnmBz;
  double whole[3] = {0.0, 0.0, 0.0};
  for (int k = 0; k < directions; ++k) {
    const double phi = 2.0 * std::numbers::pi * (k + 0.5) / directions;
    for (int i = 0; i < 3; ++i) {
      const RnmVec& b = kRnmBasis[static_cast<std::size_t>(i)];
      const double a = b[0] * std::cos(phi) + b[1] * std::sin(phi);
      const double lo = std::max(0.0, std::atan2(-a, bz));
      whole[i] += a * ((std::numbers::pi / 2 - lo) / 2 - std::sin(2 * lo) / 4) +
                  bz * std::cos(lo) * std::cos(lo) / 2;
    }
  }
  return {static_cast<float>(1.0 / whole[0]), static_cast<float>(1.0 / whole[1]),
          static_cast<float>(1.0 / whole[2]), shadowed ? 1 : 0};
}

}  // namespace

std::vector<float> texel_heights_f32(const HeightField& field, double depth) {
  std::vector<float> out(field.values.size());
  const double scale = depth * field.width;
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = static_cast<float>(static_cast<double>(field.values[i]) * scale);
  return out;
}

namespace {

// Wrap: each line is pre-rolled until the early-exit bound proves its first output sample
// exact, and by at least this many samples (later samples see farther still). Measured on the
// test maps: 0 -> 64 changes rms |dc| by 4 %, one full period by 2 % more at 20 % more time.
constexpr int kSweepMinPreroll = 64;

// One sweep azimuth: the walk frame B (the map, or its transpose for shallow azimuths, so that
// |line slope| <= 1 and a work-item's lanes are adjacent B-columns), the line slope and the
// walk direction. phi_k = 2 pi (k + phase) / count.
struct SweepDirectionInfo {
  HbSweepDirection dir;
  int walk_sign;
  float step_length;
};

std::vector<SweepDirectionInfo> sweep_directions(int count, double phase) {
  std::vector<SweepDirectionInfo> out;
  for (int k = 0; k < count; ++k) {
    const double phi = 2.0 * std::numbers::pi * (k + phase) / count;
    const double dcol = std::cos(phi), drow = -std::sin(phi);  // +y is up the image
    const bool transposed = std::abs(dcol) > std::abs(drow);
    const double along = transposed ? dcol : drow, across = transposed ? drow : dcol;
    double slope = across / along;
    if (std::abs(slope) < 1e-12) slope = 0.0;  // axis-aligned: lines through texel centres
    SweepDirectionInfo d{};
    // Snapped like the slope: cos(pi/2) is 6e-17, and the kernels test components against 0.
    auto snap = [](double v) { return static_cast<float>(std::abs(v) < 1e-12 ? 0.0 : v); };
    d.dir = {snap(std::cos(phi)), snap(std::sin(phi)), static_cast<float>(slope),
             transposed ? 1 : 0};
    d.walk_sign = along > 0 ? 1 : -1;
    d.step_length = static_cast<float>(std::sqrt(1.0 + slope * slope));
    out.push_back(d);
  }
  return out;
}

// One device bake: the buffers and kernels of a plan, and its stages as methods. Memory is
// O(texels x outputs): horizons never outlive the chunk that computed them.
class DeviceBake {
 public:
  DeviceBake(cl::Device& device, const EngineOptions& options, int lanes, const BakeSpec& spec,
             const Plan& plan, int width, int height, const ProgressCallback& progress,
             const CancelToken* cancel)
      : device_(device),
        options_(options),
        lanes_(lanes),
        spec_(spec),
        plan_(plan),
        progress_(progress),
        cancel_(cancel),
        estimate_(estimate_cost(spec, width, height, lanes)) {
    grid_.width = width;
    grid_.height = height;
    grid_.stride = (width + lanes - 1) / lanes * lanes;
    grid_.guard = lanes + 1;
    grid_.padded_stride = width + 2 * grid_.guard;
    grid_.wrap = spec.borders == Borders::wrap ? 1 : 0;
    out_.device_id = device.info().id;
    out_.device_name = device.info().name;
    out_.lanes = lanes;
    plane_ = static_cast<std::size_t>(grid_.stride) * height;
    texels_ = static_cast<std::size_t>(width) * height;
  }

  // Heights in texel units with guard columns (wrapped or edge-clamped) for lane-packed loads.
  void upload_heights(const HeightField& field) {
    report(0.0, "upload");
    const std::vector<float> heights = texel_heights_f32(field, spec_.depth);
    const int w = grid_.width;
    grid_.h_max = *std::max_element(heights.begin(), heights.end());
    std::vector<float> padded(static_cast<std::size_t>(grid_.padded_stride) * grid_.height);
    for (int r = 0; r < grid_.height; ++r)
      for (int j = 0; j < grid_.padded_stride; ++j) {
        int col = j - grid_.guard;
        col = grid_.wrap ? ((col % w) + w) % w : std::clamp(col, 0, w - 1);
        padded[static_cast<std::size_t>(r) * grid_.padded_stride + j] =
            heights[static_cast<std::size_t>(r) * w + col];
      }
    heights_ = create(padded.size() * sizeof(float));
    device_.write(heights_, padded.data(), padded.size() * sizeof(float));
    if (spec_.horizon.algorithm == Algorithm::sweep &&
        (plan_.horizon_integrate || plan_.horizon_map)) {
      // The sweep's walk frame for shallow azimuths: the transpose, with the same guards.
      grid_t_ = grid_;
      grid_t_.width = grid_.height;
      grid_t_.height = w;
      grid_t_.padded_stride = grid_t_.width + 2 * grid_.guard;
      std::vector<float> padded_t(static_cast<std::size_t>(grid_t_.padded_stride) * w);
      const int ht = grid_.height;
      for (int r = 0; r < w; ++r)
        for (int j = 0; j < grid_t_.padded_stride; ++j) {
          int col = j - grid_.guard;
          col = grid_.wrap ? ((col % ht) + ht) % ht : std::clamp(col, 0, ht - 1);
          padded_t[static_cast<std::size_t>(r) * grid_t_.padded_stride + j] =
              heights[static_cast<std::size_t>(col) * w + r];
        }
      heights_t_ = upload_strips(padded_t, grid_t_.padded_stride, w);
      heights_s_ = upload_strips(padded, grid_.padded_stride, grid_.height);
    }
    allocate_planes();
    end_stage("upload");
  }

  // A padded height layout re-stored in column strips for the sweep's walk
  // (horizon_sweep.cl): strip k holds padded columns [k L, k L + 2 L) of every row, rows
  // contiguous; columns past the padded width repeat its last one (never read unmasked).
  cl::Buffer upload_strips(const std::vector<float>& padded, int padded_stride, int rows) {
    const int l = lanes_, strips = (padded_stride + l - 1) / l;
    std::vector<float> out(static_cast<std::size_t>(strips) * rows * 2 * l);
    std::size_t o = 0;
    for (int k = 0; k < strips; ++k)
      for (int r = 0; r < rows; ++r)
        for (int j = 0; j < 2 * l; ++j)
          out[o++] = padded[static_cast<std::size_t>(r) * padded_stride +
                            std::min(k * l + j, padded_stride - 1)];
    cl::Buffer b = create(out.size() * sizeof(float));
    device_.write(b, out.data(), out.size() * sizeof(float));
    return b;
  }

  // Given unit normals (interleaved x,y,z) instead of heights: integrate_horizons' entry.
  void upload_normals(const std::vector<float>& normals) {
    allocate_planes();
    std::vector<float> planar[3];
    for (auto& p : planar) p.assign(plane_, 0.0f);
    for (int r = 0; r < grid_.height; ++r)
      for (int c = 0; c < grid_.width; ++c)
        for (int a = 0; a < 3; ++a)
          planar[a][static_cast<std::size_t>(r) * grid_.stride + c] =
              normals[3 * (static_cast<std::size_t>(r) * grid_.width + c) + a];
    device_.write(nx_, planar[0].data(), plane_ * sizeof(float));
    device_.write(ny_, planar[1].data(), plane_ * sizeof(float));
    device_.write(nz_, planar[2].data(), plane_ * sizeof(float));
  }

  // Every kernel this plan needs, and only those (program binaries cached per device).
  void build(bool from_slopes) {
    const std::string options = program_options(lanes_, plan_, spec_);
    for (MapKind kind : plan_.surface_maps)
      k_surface_.push_back(device_.kernel(
          cl::compose_source({"shared/hbake_params.h", "common.cl", map_info(kind).surface->file}),
          "-DLANES=1" + rnm_basis_options(), map_info(kind).surface->entry));
    if (plan_.normals && !from_slopes)
      k_normals_ =
          device_.kernel(cl::compose_source({"shared/hbake_params.h", "common.cl", "normals.cl"}),
                         options, "compute_normals");
    if (plan_.normals)
      k_finalize_ =
          device_.kernel(cl::compose_source({"shared/hbake_params.h", "common.cl", "finalize.cl"}),
                         options, "finalize_maps");
    if (spec_.horizon.algorithm == Algorithm::sweep && !from_slopes) {
      if (plan_.horizon_integrate || plan_.horizon_map) build_sweep(options);
      end_stage("build");
      return;
    }
    if (plan_.horizon_integrate)
      k_integrate_ = device_.kernel(
          from_slopes ? cl::compose_source({"shared/hbake_params.h", "common.cl", "integrate.cl",
                                            "integrate_slopes.cl"})
                      : cl::compose_source({"shared/hbake_params.h", "common.cl", "integrate.cl",
                                            "horizon_march.cl", "march_integrate.cl"}),
          options, from_slopes ? "integrate_slopes" : "march_integrate");
    if (plan_.horizon_map)
      k_horizon_ = device_.kernel(
          cl::compose_source({"shared/hbake_params.h", "common.cl", "horizon_march.cl"}),
          "-DLANES=" + std::to_string(lanes_) + rnm_basis_options(), "march_horizon_map");
    end_stage("build");
  }

  void normals() {
    if (!plan_.normals) return;
    check_cancel(cancel_);
    report(0.02, "normals");
    cl::Kernel& k = k_normals_;
    k.set_arg(0, grid_);
    k.set_arg(1, heights_);
    k.set_arg(2, nx_);
    k.set_arg(3, ny_);
    k.set_arg(4, nz_);
    device_.launch(k, texel_range());
    end_stage("normals");
  }

  void march_integrate() {
    if (!plan_.horizon_integrate) return;
    report(progress_at(0), "horizon_integrate");
    cl::Buffer dirs = upload_directions(spec_.horizon.directions, 0.5);
    cl::Kernel& k = k_integrate_;
    k.set_arg(0, grid_);
    k.set_arg(2, dirs);
    k.set_arg(3, heights_);
    bind_accumulators(k, 4);
    run_chunks(k, spec_.horizon.directions, "horizon_integrate", 0);
    end_stage("horizon_integrate");
  }

  // D planes of tan(theta_h), width x height each (dense), in one launch per direction batch.
  void integrate_slopes(const std::vector<float>& slopes, int directions) {
    cl::Buffer dirs = upload_directions(directions, 0.5);
    std::vector<float> planar(plane_ * directions, 0.0f);
    for (int k = 0; k < directions; ++k)
      for (int r = 0; r < grid_.height; ++r)
        for (int c = 0; c < grid_.width; ++c)
          planar[k * plane_ + static_cast<std::size_t>(r) * grid_.stride + c] =
              slopes[k * texels_ + static_cast<std::size_t>(r) * grid_.width + c];
    cl::Buffer d_slopes = create(planar.size() * sizeof(float));
    device_.write(d_slopes, planar.data(), planar.size() * sizeof(float));
    cl::Kernel& k = k_integrate_;
    k.set_arg(0, grid_);
    k.set_arg(2, dirs);
    k.set_arg(3, d_slopes);
    bind_accumulators(k, 4);
    HbMarchChunk chunk{};
    chunk.rows = grid_.height;
    chunk.dir_end = directions;
    k.set_arg(1, chunk);
    device_.launch(k, {static_cast<std::size_t>(grid_.stride / lanes_),
                       static_cast<std::size_t>(grid_.height)});
    end_stage("integrate");
  }

  void sweep_integrate() {
    if (!plan_.horizon_integrate) return;
    report(progress_at(0), "horizon_integrate");
    const int directions = spec_.horizon.directions;
    const auto table = sweep_directions(directions, 0.5);
    std::vector<HbSweepDirection> dirs;
    for (const auto& d : table) dirs.push_back(d.dir);
    cl::Buffer d_dirs = create(dirs.size() * sizeof(HbSweepDirection));
    device_.write(d_dirs, dirs.data(), dirs.size() * sizeof(HbSweepDirection));
    cl::Kernel& k = k_integrate_;
    k.set_arg(0, grid_);
    k.set_arg(2, slot_layout_);
    k.set_arg(3, d_dirs);
    k.set_arg(4, slots_);
    k.set_arg(5, heights_);
    bind_accumulators(k, 6);
    // Row bands of about 16 M texel-directions per integration launch.
    const int h = grid_.height;
    std::optional<cl::Event> previous;
    for (int d0 = 0; d0 < directions; d0 += sweep_batch_) {
      const int d1 = std::min(directions, d0 + sweep_batch_);
      for (int d = d0; d < d1; ++d) sweep_direction(table[static_cast<std::size_t>(d)], d - d0);
      const int band = static_cast<int>(
          std::clamp<std::int64_t>(16'000'000 / (std::int64_t{grid_.width} * (d1 - d0)), 1, h));
      cl::Event last;
      for (int r0 = 0; r0 < h; r0 += band) {
        check_cancel(cancel_);
        HbMarchChunk chunk{};
        chunk.row_begin = r0;
        chunk.rows = band;
        chunk.dir_begin = d0;
        chunk.dir_end = d1;
        k.set_arg(1, chunk);
        last = device_.launch(
            k, {static_cast<std::size_t>(grid_.stride / lanes_), static_cast<std::size_t>(band)});
        ++out_.chunks;
      }
      // One batch in flight behind the one being enqueued: progress and cancel stay current.
      if (previous) previous->wait();
      previous = last;
      report(progress_at(d0), "horizon_integrate");
    }
    end_stage("horizon_integrate");
  }

  // raw: tan(theta_h) instead of sin (Engine::sweep_slopes), azimuths 2 pi (j + phase) / K.
  void sweep_horizon_map(bool raw = false, double phase = 0.0) {
    if (!plan_.horizon_map) return;
    report(progress_at(plan_.horizon_integrate ? spec_.horizon.directions : 0), "horizon_map");
    const int k_az = spec_.horizon.map_azimuths;
    const auto table = sweep_directions(k_az, phase);
    horizon_ = create(texels_ * k_az * sizeof(float));
    cl::Kernel& k = k_horizon_;
    for (int j = 0; j < k_az; ++j) {
      check_cancel(cancel_);
      sweep_direction(table[static_cast<std::size_t>(j)], 0);
      unsigned a = 0;
      k.set_arg(a++, grid_);
      k.set_arg(a++, slot_layout_);
      k.set_arg(a++, table[static_cast<std::size_t>(j)].dir);
      k.set_arg(a++, j);
      k.set_arg(a++, k_az);
      k.set_arg(a++, raw ? 1 : 0);
      k.set_arg(a++, slots_);
      k.set_arg(a++, heights_);
      k.set_arg(a++, horizon_);
      device_.launch(k, texel_range_lanes()).wait();
      ++out_.chunks;
    }
    end_stage("horizon_map");
  }

  void horizon_map() {
    if (!plan_.horizon_map) return;
    report(progress_at(plan_.horizon_integrate ? spec_.horizon.directions : 0), "horizon_map");
    const int k_az = spec_.horizon.map_azimuths;
    cl::Buffer dirs = upload_directions(k_az, 0.0);
    horizon_ = create(texels_ * k_az * sizeof(float));
    cl::Kernel& k = k_horizon_;
    k.set_arg(0, grid_);
    k.set_arg(2, dirs);
    k.set_arg(3, heights_);
    k.set_arg(4, horizon_);
    run_chunks(k, k_az, "horizon_map", k_az);
    end_stage("horizon_map");
  }

  // Surface maps (maps.hpp MapSource::surface): one launch each over the heights.
  void surface_maps() {
    for (std::size_t i = 0; i < plan_.surface_maps.size(); ++i) {
      check_cancel(cancel_);
      const MapKind kind = plan_.surface_maps[i];
      const MapDescriptor& d = map_info(kind);
      report(0.95, d.name);
      MapImage m = make_map(kind, spec_, grid_.width, grid_.height);
      cl::Buffer out = create(m.pixels.size() * sizeof(float));
      cl::Kernel& k = k_surface_[i];
      k.set_arg(0, grid_);
      k.set_arg(1, heights_);
      k.set_arg(2, d.surface->params(spec_, grid_.width, grid_.height));
      k.set_arg(3, out);
      device_.launch(k, texel_range());
      device_.read(out, m.pixels.data(), m.pixels.size() * sizeof(float));
      produced_.push_back(std::move(m));
      end_stage(d.name);
    }
  }

  // Accumulated integrals -> interleaved maps on the device, then read back in spec order.
  // finalize.cl's arguments: the normals, the accumulators in accumulator-table order, then one
  // output per finalize map in map-table order (a 4-byte placeholder where a map is not wanted).
  BakeOutput finish(int directions) {
    std::vector<std::pair<MapKind, cl::Buffer>> outputs;
    for (const MapDescriptor& d : map_table()) {
      if (d.source != MapSource::finalize) continue;
      const bool want = spec_.wants(d.kind);
      outputs.emplace_back(d.kind, create(want ? texels_ * d.channels(spec_).size() * 4 : 4));
    }
    if (plan_.normals) {
      check_cancel(cancel_);
      report(0.96, "finalize");
      // Per-direction constants summed once, in double (METHOD 8).
      const double dphi = 2.0 * std::numbers::pi / directions;
      const HbFinalize f{static_cast<float>(3.0 * dphi / (2.0 * std::numbers::pi)),
                         static_cast<float>(dphi / std::numbers::pi), static_cast<float>(dphi),
                         spec_.format.normal_y_down ? -1.0f : 1.0f};
      cl::Kernel& k = k_finalize_;
      unsigned a = 0;
      k.set_arg(a++, grid_);
      k.set_arg(a++, f);
      k.set_arg(a++, rnm_finalize(directions, plan_.accumulates(Accumulator::rnm)));
      for (cl::Buffer* b : {&nx_, &ny_, &nz_}) k.set_arg(a++, *b);
      for (const AccumulatorInfo& acc : accumulator_table()) k.set_arg(a++, accumulator(acc.id));
      for (auto& [kind, buffer] : outputs) k.set_arg(a++, buffer);
      device_.launch(k, texel_range());
      end_stage("finalize");
    }
    report(0.98, "readback");
    for (auto& [kind, buffer] : outputs) {
      if (!spec_.wants(kind)) continue;
      MapImage m = make_map(kind, spec_, grid_.width, grid_.height);
      device_.read(buffer, m.pixels.data(), m.pixels.size() * sizeof(float));
      produced_.push_back(std::move(m));
    }
    if (plan_.horizon_map) {
      MapImage m = make_map(MapKind::horizon, spec_, grid_.width, grid_.height);
      device_.read(horizon_, m.pixels.data(), m.pixels.size() * sizeof(float));
      produced_.push_back(std::move(m));
    }
    end_stage("readback");
    report(1.0, "done");
    out_.maps = in_spec_order(spec_, std::move(produced_));
    out_.device_bytes = device_bytes_;
    return std::move(out_);
  }

 private:
  // The sweep's kernels, slot planes and hull scratch, sized for this map.
  void build_sweep(const std::string& options) {
    // Wrap: pre-roll at most two tile lengths (the march's full range); a bounded hull
    // scratch (<= 32 MiB) and short launches; directions batched per integration launch.
    const SweepSizing z = sweep_sizing(grid_.width, grid_.height, grid_.wrap != 0, lanes_,
                                       spec_.horizon.directions, options_.sweep_batch);
    preroll_cap_ = z.preroll_cap;
    stack_cap_ = z.stack_cap;
    stack_lines_ = z.stack_lines;
    sweep_batch_ = z.batch;
    slot_layout_.stride = z.slot_stride;
    slot_layout_.plane = z.slot_plane;
    // Two planes per direction: the horizon point's height and its distance along the line.
    slots_ = create(z.slot_bytes);
    device_.fill_zero(slots_);
    stack_ = create(z.stack_bytes);
    const std::string sweep_options =
        options + " -DSTACK_CAP=" + std::to_string(stack_cap_) +
        " -DSWEEP_SAMPLING=" + std::to_string(options_.sweep_sampling);
    k_sweep_ = device_.kernel(cl::compose_source({"shared/hbake_params.h", "common.cl",
                                                  "sweep_layout.cl", "horizon_sweep.cl"}),
                              sweep_options, "sweep_horizons");
    const std::string integrate_source =
        cl::compose_source({"shared/hbake_params.h", "common.cl", "integrate.cl", "sweep_layout.cl",
                            "sweep_integrate.cl"});
    if (plan_.horizon_integrate)
      k_integrate_ = device_.kernel(integrate_source, sweep_options, "sweep_integrate");
    if (plan_.horizon_map)
      k_horizon_ = device_.kernel(integrate_source, sweep_options, "sweep_horizon_map");
  }

  // Sweeps one azimuth into slot plane `plane`, in launches of stack_lines_ lines.
  void sweep_direction(const SweepDirectionInfo& d, int plane) {
    const HbGrid& b = d.dir.transposed ? grid_t_ : grid_;
    const cl::Buffer& heights = d.dir.transposed ? heights_t_ : heights_s_;
    const double s = d.dir.line_slope;
    int j_begin = 0, j_end = b.width;
    if (!b.wrap) {
      // Every line that meets the map: B-column j + s r in [0, width - 1] for some row.
      j_begin = s > 0 ? static_cast<int>(std::floor(-s * (b.height - 1))) - 1 : -1;
      j_end = b.width + 1 + (s < 0 ? static_cast<int>(std::ceil(-s * (b.height - 1))) : 0);
    }
    cl::Kernel& k = k_sweep_;
    k.set_arg(0, b);
    k.set_arg(1, d.dir);
    k.set_arg(3, slot_layout_);
    k.set_arg(4, heights);
    k.set_arg(5, stack_);
    k.set_arg(6, slots_);
    for (int j0 = j_begin; j0 < j_end; j0 += stack_lines_) {
      check_cancel(cancel_);
      HbSweepChunk ch{};
      ch.line_begin = j0;
      ch.line_end = std::min(j_end, j0 + stack_lines_);
      ch.walk_sign = d.walk_sign;
      ch.preroll_cap = preroll_cap_;
      ch.preroll_min = kSweepMinPreroll;
      ch.step_length = d.step_length;
      ch.stack_lines = stack_lines_;
      ch.slot_offset = 2 * plane * slot_layout_.plane;
      k.set_arg(2, ch);
      const int lines = ch.line_end - ch.line_begin;
      // CPUs: one work-item per work-group, so PoCL spreads a launch's few long work-items
      // over every core; GPUs: the runtime's choice (one-item groups would idle the SIMD).
      device_.launch(k, {static_cast<std::size_t>((lines + lanes_ - 1) / lanes_), 1},
                     device_.info().kind == "cpu" ? std::array<std::size_t, 2>{1, 1}
                                                  : std::array<std::size_t, 2>{0, 0});
      ++out_.chunks;
    }
  }

  std::array<std::size_t, 2> texel_range_lanes() const {
    return {static_cast<std::size_t>(grid_.stride / lanes_),
            static_cast<std::size_t>(grid_.height)};
  }

  std::array<std::size_t, 2> texel_range() const {
    return {static_cast<std::size_t>(grid_.stride), static_cast<std::size_t>(grid_.height)};
  }

  // Every buffer of the bake goes through here, so the manifest can show what was allocated
  // (and the cost model's memory estimate can be checked against it).
  cl::Buffer create(std::size_t bytes) {
    device_bytes_ += bytes;
    return device_.create_buffer(bytes);
  }

  void allocate_planes() {
    auto planes = [&](bool needed, int n) {
      cl::Buffer b = create(needed ? plane_ * n * sizeof(float) : 4);
      device_.fill_zero(b);
      return b;
    };
    nx_ = planes(plan_.normals, 1);
    ny_ = planes(plan_.normals, 1);
    nz_ = planes(plan_.normals, 1);
    acc_.clear();
    for (const AccumulatorInfo& a : accumulator_table())
      acc_.push_back(planes(plan_.accumulates(a.id), a.planes));
  }

  const cl::Buffer& accumulator(Accumulator id) const {
    for (std::size_t i = 0; i < accumulator_table().size(); ++i)
      if (accumulator_table()[i].id == id) return acc_[i];
    throw Error(ErrorCode::internal, "accumulator missing");
  }

  // The normals, then the accumulators in accumulator-table order (integrate.cl's kernels).
  void bind_accumulators(cl::Kernel& k, unsigned first) {
    for (cl::Buffer* b : {&nx_, &ny_, &nz_}) k.set_arg(first++, *b);
    for (const cl::Buffer& b : acc_) k.set_arg(first++, b);
  }

  cl::Buffer upload_directions(int count, double phase) {
    const auto dirs = march_directions(count, phase, grid_.width, grid_.height, spec_.borders,
                                       radius_texels(spec_, grid_.width), spec_.horizon.steps);
    cl::Buffer b = create(dirs.size() * sizeof(HbDirection));
    device_.write(b, dirs.data(), dirs.size() * sizeof(HbDirection));
    return b;
  }

  // Progress over the horizon work (integration directions, then horizon-map azimuths).
  double progress_at(double directions_done) const {
    const double total = (plan_.horizon_integrate ? spec_.horizon.directions : 0) +
                         (plan_.horizon_map ? spec_.horizon.map_azimuths : 0);
    return 0.05 + 0.9 * (total > 0 ? directions_done / total : 1.0);
  }

  // Row bands x direction batches of about options_.chunk_samples march samples each, with
  // a constant global shape (the last band padded) so PoCL never re-specialises a kernel.
  // Two chunks stay in flight; the cancel token is checked before each enqueue.
  void run_chunks(cl::Kernel& kernel, int directions, const std::string& stage, int out_channels) {
    const int h = grid_.height, steps = spec_.horizon.steps;
    const std::int64_t row_cost = std::int64_t{grid_.width} * steps;
    // Whole direction groups per launch: the accumulation order, hence every bit of the
    // result, does not depend on the chunk size (HB_DIR_GROUP, integrate.cl).
    const int dir_batch = static_cast<int>(std::min<std::int64_t>(
        directions, std::max<std::int64_t>(HB_DIR_GROUP, options_.chunk_samples / row_cost /
                                                             HB_DIR_GROUP * HB_DIR_GROUP)));
    const int band = static_cast<int>(
        std::clamp<std::int64_t>(options_.chunk_samples / (row_cost * dir_batch), 1, h));
    const double base =
        plan_.horizon_integrate && stage == "horizon_map" ? spec_.horizon.directions : 0.0;
    const bool start_at_zero = spec_.borders == Borders::wrap && !spec_.horizon.max_distance;
    std::deque<std::pair<cl::Event, double>> in_flight;
    auto retire = [&] {
      in_flight.front().first.wait();
      report(progress_at(base + in_flight.front().second), stage);
      in_flight.pop_front();
    };
    const std::int64_t total_chunks =
        ((h + band - 1) / band) * std::int64_t{(directions + dir_batch - 1) / dir_batch};
    std::int64_t launched = 0;
    for (int d0 = 0; d0 < directions; d0 += dir_batch) {
      for (int r0 = 0; r0 < h; r0 += band) {
        check_cancel(cancel_);
        HbMarchChunk chunk{};
        chunk.row_begin = r0;
        chunk.rows = band;
        chunk.dir_begin = d0;
        chunk.dir_end = std::min(directions, d0 + dir_batch);
        chunk.steps = steps;
        chunk.start_at_zero = start_at_zero ? 1 : 0;
        chunk.out_channels = out_channels;
        kernel.set_arg(1, chunk);
        cl::Event ev = device_.launch(kernel, {static_cast<std::size_t>(grid_.stride / lanes_),
                                               static_cast<std::size_t>(band)});
        ++launched;
        ++out_.chunks;
        in_flight.emplace_back(ev, directions * static_cast<double>(launched) / total_chunks);
        if (in_flight.size() > 2) retire();
      }
    }
    while (!in_flight.empty()) retire();
  }

  void report(double fraction, const std::string& stage) {
    if (!progress_) return;
    fraction = std::clamp(fraction, 0.0, 1.0);
    progress_({fraction, stage, calibrated_eta(estimate_, seconds_since(bake_t0_), fraction)});
  }

  void end_stage(const std::string& name) {
    device_.finish();
    out_.stages.push_back({name, seconds_since(stage_t0_)});
    stage_t0_ = Clock::now();
  }

  cl::Device& device_;
  const EngineOptions& options_;
  const int lanes_;
  const BakeSpec& spec_;
  const Plan& plan_;
  const ProgressCallback progress_;  // a copy: callers may pass a temporary
  const CancelToken* cancel_;
  HbGrid grid_{}, grid_t_{};  // the map, and its transpose (sweep)
  std::size_t plane_ = 0, texels_ = 0;
  cl::Buffer heights_, heights_s_, heights_t_, nx_, ny_, nz_, horizon_;
  std::vector<cl::Buffer> acc_;  // accumulator_table() order
  std::vector<MapImage> produced_;
  std::vector<cl::Kernel> k_surface_;  // plan_.surface_maps order
  std::uint64_t device_bytes_ = 0;
  cl::Buffer slots_, stack_;  // sweep: slot planes of one batch, hull scratch of one launch
  HbSlotLayout slot_layout_{};
  int preroll_cap_ = 0, stack_cap_ = 1, stack_lines_ = 1, sweep_batch_ = 1;
  cl::Kernel k_normals_, k_integrate_, k_horizon_, k_finalize_, k_sweep_;
  BakeOutput out_;
  Clock::time_point stage_t0_ = Clock::now();
  const Clock::time_point bake_t0_ = Clock::now();
  const CostEstimate estimate_;  // for the ETA in progress reports
};

}  // namespace

Engine::Engine(const std::string& device_selector, EngineOptions options)
    : device_(cl::Device::open(device_selector)), options_(options) {
  // CPUs: as many lanes as the device's preferred float vector (PoCL on AVX-512: 16);
  // GPUs: 1, their SIMD runs across work-items already.
  int preferred = 1;
  while (preferred * 2 <= std::min(device_.info().preferred_float_width, 16)) preferred *= 2;
  lanes_ = options_.lanes > 0 ? options_.lanes : (device_.info().kind == "cpu" ? preferred : 1);
  if (lanes_ != 1 && lanes_ != 2 && lanes_ != 4 && lanes_ != 8 && lanes_ != 16)
    throw Error(ErrorCode::invalid_spec, "lanes must be 1, 2, 4, 8 or 16", "lanes");
  if (options_.chunk_samples <= 0)
    options_.chunk_samples = device_.info().kind == "gpu" ? 4'000'000'000LL : 150'000'000LL;
}

CostEstimate Engine::estimate(const BakeSpec& spec, int width, int height) const {
  return estimate_cost(spec, width, height, lanes_);
}

BakeOutput Engine::bake(const HeightField& field, const BakeSpec& spec,
                        const ProgressCallback& progress, const CancelToken* cancel) {
  check_heights(field, spec.depth);  // METHOD 8: NaN/Inf and overflowing heights are errors
  const Plan plan = plan_bake(spec);
  check_cancel(cancel);
  if (!plan.on_device) return bake_exact(field, spec, plan, progress, cancel);

  DeviceBake run(device_, options_, lanes_, spec, plan, field.width, field.height, progress,
                 cancel);
  run.upload_heights(field);
  run.build(false);
  run.normals();
  run.surface_maps();
  if (spec.horizon.algorithm == Algorithm::sweep) {
    run.sweep_integrate();
    run.sweep_horizon_map();
  } else {
    run.march_integrate();
    run.horizon_map();
  }
  return run.finish(spec.horizon.directions);
}

std::vector<float> Engine::sweep_slopes(const HeightField& field, const BakeSpec& spec,
                                        int directions, double phase) {
  BakeSpec s = spec;
  s.horizon.algorithm = Algorithm::sweep;
  s.horizon.map_azimuths = directions;
  s.outputs = {MapKind::horizon};
  const Plan plan = plan_bake(s);
  DeviceBake run(device_, options_, lanes_, s, plan, field.width, field.height, {}, nullptr);
  run.upload_heights(field);
  run.build(false);
  run.sweep_horizon_map(true, phase);
  const MapImage m = std::move(run.finish(directions).maps.front());
  // Interleaved (texel, direction) -> planes (direction, texel).
  const std::size_t texels = static_cast<std::size_t>(field.width) * field.height;
  std::vector<float> planes(texels * directions);
  for (std::size_t i = 0; i < texels; ++i)
    for (int k = 0; k < directions; ++k) planes[k * texels + i] = m.pixels[i * directions + k];
  return planes;
}

std::vector<MapImage> Engine::integrate_horizons(int width, int height,
                                                 const std::vector<float>& normals,
                                                 const std::vector<float>& slopes, int directions,
                                                 const BakeSpec& spec) {
  const std::size_t texels = static_cast<std::size_t>(width) * height;
  if (width <= 0 || height <= 0 || directions <= 0 || normals.size() != 3 * texels ||
      slopes.size() != texels * directions)
    throw Error(ErrorCode::internal, "integrate_horizons: inconsistent sizes");
  BakeSpec s = spec;
  s.outputs.erase(std::remove(s.outputs.begin(), s.outputs.end(), MapKind::horizon),
                  s.outputs.end());
  Plan plan = plan_bake(s);
  DeviceBake run(device_, options_, lanes_, s, plan, width, height, {}, nullptr);
  run.upload_normals(normals);
  run.build(true);
  if (plan.horizon_integrate) run.integrate_slopes(slopes, directions);
  return run.finish(directions).maps;
}

}  // namespace hbake
