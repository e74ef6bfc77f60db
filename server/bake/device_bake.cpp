#include "bake/device_bake.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include "bake/cost_model.hpp"
#include "bake/device_layout.hpp"
#include "bake/maps.hpp"
#include "bake/march_schedule.hpp"
#include "bake/program_variants.hpp"
#include "bake/rnm_basis.hpp"
#include "bake/work_groups.hpp"
#include "common/error.hpp"

namespace hbake {

static_assert(sizeof(HbGrid) == 40 && sizeof(HbMarchChunk) == 32 && sizeof(HbDirection) == 16 &&
              sizeof(HbFinalize) == 16 && sizeof(HbSweepDirection) == 16 &&
              sizeof(HbSweepChunk) == 32 && sizeof(HbSlotLayout) == 16 &&
              sizeof(HbRnmFinalize) == 16 && sizeof(HbSurfaceParams) == 64 &&
              sizeof(HbSceneBand) == 32 && sizeof(HbSceneFinalize) == 80);

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

int accumulate_bits(const Plan& plan) {
  int bits = 0;
  for (Accumulator a : plan.accumulators) bits |= accumulator_info(a).bit;
  return bits;
}

int output_bits(const BakeSpec& spec) {
  int bits = 0;
  for (MapKind kind : spec.outputs) {
    const MapDescriptor& d = map_info(kind);
    if (d.source == MapSource::finalize) bits |= d.finalize_bit(spec);
  }
  return bits;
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

cl::Event launch_texels(PassContext& ctx, cl::Kernel& kernel, std::array<std::size_t, 2> global,
                        bool lane_packed) {
  const LaunchShape shape = texel_launch(ctx.launch, global, lane_packed);
  return ctx.device.launch(kernel, shape.global, shape.local);
}

void zero_buffer(PassContext& ctx, cl::Buffer& buffer) {
  if (buffer.bytes() % sizeof(float) != 0)
    throw Error(ErrorCode::internal, "zero_buffer: not a whole number of floats");
  auto k = kernels::build<kernels::ZeroFloats>(ctx.device, kernels::kZeroFloats,
                                               program_options(ctx.lanes));
  const std::uint64_t n = buffer.bytes() / sizeof(float);
  launch_texels(ctx, k.bind(buffer, n), {static_cast<std::size_t>(n), 1}, false);
}

void PassContext::check_cancel() const {
  if (cancel && cancel->canceled()) throw Error(ErrorCode::canceled, "bake canceled");
}

DeviceBake::DeviceBake(cl::Device& device, const EngineOptions& options, int lanes,
                       const BakeSpec& spec, const Plan& plan, int width, int height,
                       const ProgressCallback& progress, const CancelToken* cancel)
    : ctx_(device, spec, plan, options),
      progress_(progress),
      estimate_(estimate_cost(spec, plan, width, height, lanes)) {
  ctx_.lanes = lanes;
  ctx_.launch = launch_view(device.info(), options.policy);
  ctx_.grid = layout::make_grid(width, height, lanes, spec.borders == Borders::wrap);
  ctx_.grid.search_slope = static_cast<float>(plan.search_slope);
  ctx_.grid.accumulate = accumulate_bits(plan);
  ctx_.grid.outputs = output_bits(spec);
  ctx_.cancel = cancel;
  // Every buffer counts against live_ while it exists; device_bytes_ is the most held at once.
  ctx_.create = [this](std::size_t bytes) {
    cl::Buffer b = ctx_.device.create_buffer(bytes, live_);
    device_bytes_ =
        std::max<std::uint64_t>(device_bytes_, static_cast<std::uint64_t>(live_->load()));
    largest_buffer_ = std::max<std::uint64_t>(largest_buffer_, bytes);
    return b;
  };
  ctx_.progress = [this](double done, const std::string& stage) {
    report(progress_at(done, stage), stage);
  };
  out_.device_id = device.info().id;
  out_.device_name = device.info().name;
  out_.device_platform = device.info().platform;
  out_.device_version = device.info().version;
  out_.driver_version = device.info().driver_version;
  out_.lanes = lanes;
  plane_ = static_cast<std::size_t>(ctx_.grid.stride) * height;
  texels_ = static_cast<std::size_t>(width) * height;
  if (plan.horizon_integrate || plan.horizon_map || plan.light_shadows) {
    const HorizonAlgorithm& a = horizon_algorithm(spec.horizon.algorithm);
    if (!a.make_pass)
      throw Error(ErrorCode::internal,
                  std::string("algorithm ") + algorithm_name(a.id) + " has no device pass");
    pass_ = a.make_pass();
  }
}

std::string DeviceBake::options() const {
  return program_options(ctx_.lanes);
}

void DeviceBake::upload_heights(const HeightField& field) {
  report(0.0, "upload");
  ctx_.texel_heights = texel_heights_f32(field, ctx_.spec.depth);
  ctx_.grid.h_max = *std::max_element(ctx_.texel_heights.begin(), ctx_.texel_heights.end());
  {
    // One transfer of the dense heights; the guard columns are laid out on the device
    // (layout.cl), from the border rule's table.
    const HbGrid& g = ctx_.grid;
    cl::Buffer texels = ctx_.create(texels_ * sizeof(float));
    ctx_.device.write(texels, ctx_.texel_heights.data(), texels_ * sizeof(float));
    const std::vector<int> source =
        layout::source_columns(g.padded_stride, g.guard, g.width, g.wrap != 0);
    cl::Buffer d_source = ctx_.create(source.size() * sizeof(int));
    ctx_.device.write(d_source, source.data(), source.size() * sizeof(int));
    ctx_.heights =
        ctx_.create(static_cast<std::size_t>(g.padded_stride) * g.height * sizeof(float));
    auto pad = kernels::build<kernels::PadHeights>(ctx_.device, kernels::kPadHeights, options());
    launch_texels(ctx_, pad.bind(g, d_source, texels, ctx_.heights),
                  {static_cast<std::size_t>(g.padded_stride), static_cast<std::size_t>(g.height)},
                  false);
    ctx_.device.finish();  // the dense copy goes before the planes are allocated
  }
  allocate_planes();
  end_stage("upload");
}

void DeviceBake::upload_normals(const std::vector<float>& normals) {
  allocate_planes();
  cl::Buffer* planes[3] = {&ctx_.nx, &ctx_.ny, &ctx_.nz};
  for (int a = 0; a < 3; ++a) {
    const std::vector<float> p = layout::planar(normals, 3, a, ctx_.grid);
    ctx_.device.write(*planes[a], p.data(), plane_ * sizeof(float));
  }
}

void DeviceBake::allocate_planes() {
  auto planes = [&](bool needed, int n) {
    cl::Buffer b = ctx_.create(needed ? plane_ * n * sizeof(float) : 4);
    zero_buffer(ctx_, b);
    return b;
  };
  ctx_.nx = planes(ctx_.plan.normals, 1);
  ctx_.ny = planes(ctx_.plan.normals, 1);
  ctx_.nz = planes(ctx_.plan.normals, 1);
  ctx_.acc.clear();
  for (const AccumulatorInfo& a : accumulator_table())
    ctx_.acc.push_back(planes(ctx_.plan.accumulates(a.id), a.planes));
  // The scene's bands per direction (one zero band when there is no scene projection).
  std::vector<HbSceneBand> bands(1, HbSceneBand{});
  if (ctx_.plan.accumulates(Accumulator::scene_c)) {
    const int d = ctx_.spec.horizon.directions;
    scene_ = scene_projection(*ctx_.spec.scene, d);
    bands.assign(static_cast<std::size_t>(d) * HB_SCENE_BANDS, HbSceneBand{});
    for (int k = 0; k < d; ++k) {
      const auto& in = scene_->bands[static_cast<std::size_t>(k)];
      if (in.size() >= HB_SCENE_BANDS)
        throw Error(ErrorCode::internal, "scene: more elevation bands than HB_SCENE_BANDS");
      for (std::size_t b = 0; b < in.size(); ++b)
        bands[k * HB_SCENE_BANDS + b] = {static_cast<float>(std::sin(in[b].elevation0)),
                                         static_cast<float>(std::cos(in[b].elevation0)),
                                         static_cast<float>(std::sin(in[b].elevation1)),
                                         static_cast<float>(std::cos(in[b].elevation1)),
                                         static_cast<float>(in[b].weight),
                                         {0.0f, 0.0f, 0.0f}};
    }
  }
  ctx_.scene_bands = ctx_.create(bands.size() * sizeof(HbSceneBand));
  ctx_.device.write(ctx_.scene_bands, bands.data(), bands.size() * sizeof(HbSceneBand));
}

void DeviceBake::build(bool from_slopes) {
  const std::string opts = options();
  cl::Device& dev = ctx_.device;
  for (MapKind kind : ctx_.plan.surface_maps) {
    const SurfaceKernel& sk = *map_info(kind).surface;
    k_surface_.push_back(kernels::build<kernels::Surface>(
        dev, kernels::surface_source(sk.file, sk.entry), program_options(1)));
  }
  if (ctx_.plan.normals && !from_slopes)
    k_normals_ = kernels::build<kernels::Normals>(dev, kernels::kNormals, opts);
  if (ctx_.plan.normals)
    k_finalize_ = kernels::build<kernels::Finalize>(dev, kernels::kFinalize, opts);
  if (from_slopes) {
    if (ctx_.plan.horizon_integrate)
      k_slopes_ = kernels::build<kernels::IntegrateSlopes>(dev, kernels::kIntegrateSlopes, opts);
  } else if (pass_) {
    pass_->prepare(ctx_, opts);
  }
  if (ctx_.plan.bounces > 0) {
    k_bounce_gather_ = kernels::build<kernels::BounceGather>(dev, kernels::kBounceGather, opts);
    k_bounce_apply_ = kernels::build<kernels::BounceApply>(dev, kernels::kBounceApply, opts);
  }
  end_stage("build");
}

void DeviceBake::normals() {
  if (!ctx_.plan.normals) return;
  ctx_.check_cancel();
  report(0.02, "normals");
  launch_texels(ctx_, k_normals_.bind(ctx_.grid, ctx_.heights, ctx_.nx, ctx_.ny, ctx_.nz),
                texel_range(), false);
  end_stage("normals");
}

void DeviceBake::surface_maps() {
  for (std::size_t i = 0; i < ctx_.plan.surface_maps.size(); ++i) {
    ctx_.check_cancel();
    const MapKind kind = ctx_.plan.surface_maps[i];
    const MapDescriptor& d = map_info(kind);
    report(0.03, d.name);
    MapImage m = make_map(kind, ctx_.spec, ctx_.grid.width, ctx_.grid.height);
    cl::Buffer out = ctx_.create(m.pixels.size() * sizeof(float));
    launch_texels(
        ctx_,
        k_surface_[i].bind(ctx_.grid, ctx_.heights,
                           d.surface->params(ctx_.spec, ctx_.grid.width, ctx_.grid.height), out),
        texel_range(), false);
    ctx_.device.read(out, m.pixels.data(), m.pixels.size() * sizeof(float));
    produced_.push_back(std::move(m));
    end_stage(d.name);
  }
}

void DeviceBake::horizon_integrate() {
  if (!ctx_.plan.horizon_integrate) return;
  report(progress_at(0, "horizon_integrate"), "horizon_integrate");
  pass_->integrate(ctx_);
  end_stage("horizon_integrate");
}

void DeviceBake::horizon_map() {
  if (!ctx_.plan.horizon_map) return;
  report(progress_at(0, "horizon_map"), "horizon_map");
  const int k = ctx_.spec.horizon.map_azimuths;
  horizon_ = ctx_.create(texels_ * k * sizeof(float));
  pass_->horizon_map(ctx_, horizon_, k);
  end_stage("horizon_map");
}

void DeviceBake::light_shadows() {
  if (!ctx_.spec.wants(MapKind::shadow)) return;
  const auto lights = ctx_.spec.scene->fixed_lights();
  MapImage m = make_map(MapKind::shadow, ctx_.spec, ctx_.grid.width, ctx_.grid.height);
  const std::size_t n = lights.size();
  if (!ctx_.plan.light_shadows) {  // no_shadow: every light is wholly visible
    std::fill(m.pixels.begin(), m.pixels.end(), 1.0f);
    produced_.push_back(std::move(m));
    return;
  }
  report(progress_at(0, "shadow"), "shadow");
  cl::Buffer out = ctx_.create(texels_ * sizeof(float));
  std::vector<float> sines(texels_);
  for (std::size_t l = 0; l < n; ++l) {
    const DirectionalLight& light = *lights[l];
    pass_->horizon_toward(ctx_, out, light.azimuth0);
    ctx_.device.read(out, sines.data(), texels_ * sizeof(float));
    for (std::size_t i = 0; i < texels_; ++i) {
      const double horizon = std::asin(std::clamp(static_cast<double>(sines[i]), -1.0, 1.0));
      m.pixels[i * n + l] =
          static_cast<float>(disk_visible_fraction(light.elevation0, light.sun_radius, horizon));
    }
  }
  produced_.push_back(std::move(m));
  end_stage("shadow");
}

void DeviceBake::integrate_from_slopes(const std::vector<float>& slopes, int directions) {
  if (!ctx_.plan.horizon_integrate) return;
  if (scene_ && directions != ctx_.spec.horizon.directions)
    throw Error(ErrorCode::internal, "scene bands are laid out for the spec's directions");
  std::optional<double> radius;
  if (ctx_.spec.horizon.max_distance) radius = *ctx_.spec.horizon.max_distance * ctx_.grid.width;
  const auto dirs = march_directions(directions, 0.5, ctx_.grid.width, ctx_.grid.height,
                                     ctx_.spec.borders, radius, ctx_.spec.horizon.steps);
  cl::Buffer d_dirs = ctx_.create(dirs.size() * sizeof(HbDirection));
  ctx_.device.write(d_dirs, dirs.data(), dirs.size() * sizeof(HbDirection));
  std::vector<float> planar(plane_ * directions, 0.0f);
  for (int k = 0; k < directions; ++k)
    for (int r = 0; r < ctx_.grid.height; ++r)
      for (int c = 0; c < ctx_.grid.width; ++c)
        planar[k * plane_ + static_cast<std::size_t>(r) * ctx_.grid.stride + c] =
            slopes[k * texels_ + static_cast<std::size_t>(r) * ctx_.grid.width + c];
  cl::Buffer d_slopes = ctx_.create(planar.size() * sizeof(float));
  ctx_.device.write(d_slopes, planar.data(), planar.size() * sizeof(float));
  HbMarchChunk chunk{};
  chunk.rows = ctx_.grid.height;
  chunk.dir_end = directions;
  launch_texels(
      ctx_,
      k_slopes_.bind(ctx_.grid, chunk, d_dirs, d_slopes, ctx_.nx, ctx_.ny, ctx_.nz, ctx_.acc[0],
                     ctx_.acc[1], ctx_.acc[2], ctx_.acc[3], ctx_.acc[4], ctx_.scene_bands),
      {static_cast<std::size_t>(ctx_.grid.stride / ctx_.lanes),
       static_cast<std::size_t>(ctx_.grid.height)},
      true);
  end_stage("integrate");
}

void DeviceBake::finalize(int directions) {
  // The horizons are done: the pass's layouts, slot planes and hull scratch go before the maps
  // are allocated (issue 12: they never coexist), and the host's texel heights with them.
  pass_.reset();
  ctx_.texel_heights = {};
  // finalize.cl's outputs: one per finalize map in map-table order (a 4-byte placeholder where a
  // map is not wanted).
  std::vector<std::pair<MapKind, cl::Buffer>>& outputs = outputs_;
  for (const MapDescriptor& d : map_table()) {
    if (d.source != MapSource::finalize) continue;
    const bool want = ctx_.spec.wants(d.kind);
    outputs.emplace_back(d.kind,
                         ctx_.create(want ? texels_ * d.channels(ctx_.spec).size() * 4 : 4));
  }
  if (outputs.size() != 5)
    throw Error(ErrorCode::internal, "finalize.cl writes 5 maps; the map table has " +
                                         std::to_string(outputs.size()) + " finalize maps");
  if (ctx_.plan.normals) {
    ctx_.check_cancel();
    report(ctx_.plan.bounces > 0 ? progress_at(0, "bounce") : 0.96, "finalize");
    // Per-direction constants summed once, in double (METHOD 8).
    const double dphi = 2.0 * std::numbers::pi / directions;
    const HbFinalize f{static_cast<float>(3.0 * dphi / (2.0 * std::numbers::pi)),
                       static_cast<float>(dphi / std::numbers::pi), static_cast<float>(dphi),
                       ctx_.spec.format.normal_y_down ? -1.0f : 1.0f};
    HbSceneFinalize sf{};
    if (scene_)
      for (int i = 0; i < 9; ++i) {
        sf.a[i] = static_cast<float>(scene_->a[static_cast<std::size_t>(i)]);
        sf.c[i] = static_cast<float>(scene_->c[static_cast<std::size_t>(i)]);
      }
    launch_texels(
        ctx_,
        k_finalize_.bind(
            ctx_.grid, f, rnm_finalize(directions, ctx_.plan.accumulates(Accumulator::rnm)), sf,
            ctx_.nx, ctx_.ny, ctx_.nz, ctx_.acc[0], ctx_.acc[1], ctx_.acc[2], ctx_.acc[3],
            ctx_.acc[4], ctx_.scene_bands, outputs[0].second, outputs[1].second, outputs[2].second,
            outputs[3].second, outputs[4].second),
        texel_range(), false);
    end_stage("finalize");
  }
  // Nothing after finalize reads the integrals (bounce starts from the finalized maps).
  for (cl::Buffer& a : ctx_.acc) a = cl::Buffer{};
  ctx_.scene_bands = cl::Buffer{};
}

void DeviceBake::bounce(const HeightField* albedo) {
  const Plan& plan = ctx_.plan;
  if (plan.bounces == 0) return;
  const Interreflection& ir = *ctx_.spec.scene->interreflection;
  auto output = [&](MapKind kind) -> cl::Buffer& {
    for (auto& [k, b] : outputs_)
      if (k == kind) return b;
    throw Error(ErrorCode::internal, "bounce: finalize wrote no " + std::string(map_name(kind)));
  };
  cl::Buffer& c = output(MapKind::shadowed_normal);
  cl::Buffer& ao = output(MapKind::ao);
  const int d = ctx_.spec.horizon.directions;
  HbBounce b{};
  b.y_sign = ctx_.spec.format.normal_y_down ? -1.0f : 1.0f;
  b.albedo = static_cast<float>(ir.albedo);
  b.want_c = plan.bounce_c ? 1 : 0;
  b.want_ao = plan.bounce_ao ? 1 : 0;
  b.cap_c = ctx_.spec.uses_scene_projection() ? 0 : 1;
  cl::Buffer rho = ctx_.create(ir.albedo_map ? texels_ * sizeof(float) : 4);
  if (ir.albedo_map) {
    if (!albedo || albedo->values.size() != texels_)
      throw Error(ErrorCode::internal, "bounce: no albedo map of the bake's size");
    ctx_.device.write(rho, albedo->values.data(), texels_ * sizeof(float));
    b.albedo_map = 1;
  }
  // The bounce-0 maps stay as the base every bounce adds to.
  auto copy_of = [&](cl::Buffer& from, bool wanted, std::size_t floats) {
    cl::Buffer to = ctx_.create(wanted ? floats * sizeof(float) : 4);
    if (wanted) ctx_.device.copy(from, to, floats * sizeof(float));
    return to;
  };
  cl::Buffer c_base = copy_of(c, plan.bounce_c, 3 * texels_);
  cl::Buffer ao_base = copy_of(ao, plan.bounce_ao, texels_);
  cl::Buffer sums = ctx_.create(5 * plane_ * sizeof(float));  // bounce.cl: c, ao, sum W
  const int steps = plan.bounce_steps;
  cl::Buffer dirs = upload_march_directions(ctx_, d, 0.5, steps);
  for (int n = 0; n < plan.bounces; ++n) {
    ctx_.check_cancel();
    zero_buffer(ctx_, sums);
    run_march_chunks(
        ctx_, d, "bounce",
        [&](const HbMarchChunk& chunk) -> cl::Kernel& {
          return k_bounce_gather_.bind(ctx_.grid, chunk, dirs, ctx_.heights, ctx_.nx, ctx_.ny,
                                       ctx_.nz, b, c, ao, rho, sums);
        },
        steps);
    launch_texels(
        ctx_,
        k_bounce_apply_.bind(ctx_.grid, b, ctx_.nx, ctx_.ny, ctx_.nz, sums, c_base, ao_base, c, ao),
        texel_range(), false);
    bounces_done_ = n + 1;
  }
  end_stage("bounce");
}

BakeOutput DeviceBake::finish() {
  report(0.98, "readback");
  // Each map's device buffer goes as soon as it is read: the process holds every map once plus
  // at most one in flight, not the output set twice.
  for (cl::Buffer* b : {&ctx_.heights, &ctx_.nx, &ctx_.ny, &ctx_.nz}) *b = cl::Buffer{};
  for (auto& [kind, buffer] : outputs_) {
    if (ctx_.spec.wants(kind)) {
      MapImage m = make_map(kind, ctx_.spec, ctx_.grid.width, ctx_.grid.height);
      ctx_.device.read(buffer, m.pixels.data(), m.pixels.size() * sizeof(float));
      produced_.push_back(std::move(m));
    }
    buffer = cl::Buffer{};
  }
  if (ctx_.plan.horizon_map) {
    MapImage m = make_map(MapKind::horizon, ctx_.spec, ctx_.grid.width, ctx_.grid.height);
    ctx_.device.read(horizon_, m.pixels.data(), m.pixels.size() * sizeof(float));
    horizon_ = cl::Buffer{};
    produced_.push_back(std::move(m));
  }
  end_stage("readback");
  report(1.0, "done");
  out_.maps = in_spec_order(ctx_.spec, std::move(produced_));
  out_.chunks = ctx_.chunks;
  out_.device_bytes = device_bytes_;
  out_.largest_buffer_bytes = largest_buffer_;
  return std::move(out_);
}

// Progress over the horizon work (integration directions, then horizon-map azimuths).
double DeviceBake::progress_at(double done, const std::string& stage) const {
  const int d = ctx_.plan.horizon_integrate ? ctx_.spec.horizon.directions : 0;
  const int k = ctx_.plan.horizon_map ? ctx_.spec.horizon.map_azimuths : 0;
  const int l = ctx_.plan.light_shadows ? 1 : 0;  // each light's horizons: about one azimuth
  const int b = ctx_.plan.bounces * ctx_.spec.horizon.directions;  // each bounce: a march
  const double base = stage == "horizon_map" ? d
                      : stage == "shadow"    ? d + k
                      : stage == "bounce" ? d + k + l + bounces_done_ * ctx_.spec.horizon.directions
                                          : 0.0;
  const int total = d + k + l + b;
  return 0.05 + 0.9 * (total > 0 ? std::min(1.0, (base + done) / total) : 1.0);
}

void DeviceBake::report(double fraction, const std::string& stage) {
  if (!progress_) return;
  fraction = std::clamp(fraction, 0.0, 1.0);
  progress_({fraction, stage, calibrated_eta(estimate_, seconds_since(bake_t0_), fraction)});
}

void DeviceBake::end_stage(const std::string& name) {
  ctx_.device.finish();
  out_.stages.push_back({name, seconds_since(stage_t0_)});
  stage_t0_ = Clock::now();
}

std::array<std::size_t, 2> DeviceBake::texel_range() const {
  return {static_cast<std::size_t>(ctx_.grid.stride), static_cast<std::size_t>(ctx_.grid.height)};
}

}  // namespace hbake
