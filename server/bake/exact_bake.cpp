// The exact algorithm (horizon.algorithm "exact", the reference preset): METHOD 6's reference
// quality — exact horizons on the bilinear surface, double precision — on the CPU, every texel
// through bake/reference.hpp, rows shared by all hardware threads.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <thread>

#include "bake/horizon_pass.hpp"
#include "bake/map_file.hpp"
#include "bake/maps.hpp"
#include "bake/reference.hpp"
#include "common/error.hpp"

namespace hbake {
namespace {

using Clock = std::chrono::steady_clock;

// Fitted to bench/accuracy.sh: per texel x direction on the reference machine.
constexpr double kSecondsPerTexelDirection = 1.5e-6;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void check_cancel(const CancelToken* cancel) {
  if (cancel && cancel->canceled()) throw Error(ErrorCode::canceled, "bake canceled");
}

// Row-by-row progress that also checks the cancel token, shared by worker threads.
struct RowCounter {
  std::atomic<int> next{0};
  std::atomic<int> done{0};
};

// The maps of an exact bake: only the wanted maps are allocated; each texel's reference values
// fill them, in the frame the format asks (normal_y_down: "-Y").
struct ExactMaps {
  ExactMaps(const BakeSpec& spec, int w, int h)
      : width(w), height(h), ysign(spec.format.normal_y_down ? -1.0 : 1.0) {
    for (MapKind kind : spec.outputs) produced.push_back(make_map(kind, spec, w, h));
    normal = wanted(MapKind::normal);
    c = wanted(MapKind::shadowed_normal);
    ao = wanted(MapKind::ao);
    bent = wanted(MapKind::bent_normal);
    horizon = wanted(MapKind::horizon);
    rnm = wanted(MapKind::rnm);
    shadow = wanted(MapKind::shadow);
    if (shadow) lights = spec.scene->fixed_lights();
  }
  ExactMaps(const ExactMaps&) = delete;  // the pointers below point into `produced`
  ExactMaps& operator=(const ExactMaps&) = delete;

  MapImage* wanted(MapKind kind) {
    for (auto& m : produced)
      if (m.name == map_name(kind)) return &m;
    return nullptr;
  }
  void put3(MapImage* m, std::size_t i, const reference::Vec3& v) const {
    if (!m) return;
    m->pixels[3 * i] = static_cast<float>(v[0]);
    m->pixels[3 * i + 1] = static_cast<float>(ysign * v[1]);
    m->pixels[3 * i + 2] = static_cast<float>(v[2]);
  }
  // rnm weights: "-Y" swaps w1 and w2 (Valve's b1 in the flipped frame is this frame's b2).
  void put_rnm(std::size_t i, const reference::Vec3& v) const {
    if (!rnm) return;
    rnm->pixels[3 * i] = static_cast<float>(v[0]);
    rnm->pixels[3 * i + 1] = static_cast<float>(ysign > 0 ? v[1] : v[2]);
    rnm->pixels[3 * i + 2] = static_cast<float>(ysign > 0 ? v[2] : v[1]);
  }

  const int width, height;
  const double ysign;
  std::vector<MapImage> produced;  // in spec.outputs order
  MapImage* normal = nullptr;
  MapImage* c = nullptr;  // shadowed_normal
  MapImage* ao = nullptr;
  MapImage* bent = nullptr;
  MapImage* horizon = nullptr;
  MapImage* rnm = nullptr;
  MapImage* shadow = nullptr;
  std::vector<const DirectionalLight*> lights;  // the shadow map's, one channel each
};

// What every texel of an exact bake reads.
struct TexelInputs {
  const BakeSpec& spec;
  const Plan& plan;
  const reference::PreparedMap& map;
  const std::optional<SceneProjection>& scene;  // set where the plan fits the scene's lights
};

// One texel's reference values, into every wanted map.
void bake_texel(const TexelInputs& in, ExactMaps& out, int col, int row) {
  const BakeSpec& spec = in.spec;
  const Plan& plan = in.plan;
  const reference::PreparedMap& map = in.map;
  const int k = spec.horizon.map_azimuths;
  const std::size_t i = static_cast<std::size_t>(row) * out.width + col;
  if (plan.horizon_integrate) {
    const std::vector<double> slopes = reference::horizon_slopes(map, col, row);
    const reference::Vec3 n = reference::normal_at(map, col, row);
    const reference::TexelMaps t = reference::integrate_slices(n, slopes, map.options().quadrature);
    out.put3(out.normal, i, t.normal);
    out.put3(out.c, i,
             in.scene ? reference::scene_fit(n, t.shadowed_normal, slopes, *in.scene)
                      : t.shadowed_normal);
    if (out.ao) out.ao->pixels[i] = static_cast<float>(t.ao);
    out.put3(out.bent, i,
             spec.bent_weighting == BentWeighting::cosine ? t.bent_cosine : t.bent_uniform);
    out.put_rnm(i, spec.rnm_shadowed ? t.rnm : t.rnm_classic);
  } else if (plan.normals) {
    const reference::Vec3 n = reference::normal_at(map, col, row);
    out.put3(out.normal, i, n);
    out.put3(out.c, i, n);  // plan.no_shadow: no texel can shadow a light of the scene
    out.put_rnm(i, reference::rnm_classic(n));
  }
  const std::vector<const DirectionalLight*>& lights = out.lights;
  for (std::size_t l = 0; l < lights.size(); ++l) {
    // plan.no_shadow: every light is wholly visible.
    const double slope = plan.light_shadows
                             ? reference::horizon_slope(map, col, row, lights[l]->azimuth0)
                             : -std::numeric_limits<double>::infinity();
    out.shadow->pixels[i * lights.size() + l] = static_cast<float>(
        disk_visible_fraction(lights[l]->elevation0, lights[l]->sun_radius, std::atan(slope)));
  }
  for (int j = 0; out.horizon && j < k; ++j) {
    const double s = reference::horizon_slope(map, col, row, 2.0 * std::numbers::pi * j / k);
    out.horizon->pixels[i * k + j] =
        static_cast<float>(std::isinf(s) && s < 0 ? -1.0 : s / std::sqrt(1.0 + s * s));
  }
}

// bake_row(row) for every row of `height`, rows shared by all hardware threads; reports
// progress as "reference" and stops early (between rows) once `cancel` is set.
template <class BakeRow>
void bake_rows(int height, const BakeRow& bake_row, const ProgressCallback& progress,
               const CancelToken* cancel) {
  RowCounter rows;
  std::atomic<bool> stop{false};
  auto worker = [&] {
    for (int row; !stop && (row = rows.next.fetch_add(1)) < height;) {
      bake_row(row);
      rows.done.fetch_add(1);
      if (cancel && cancel->canceled()) stop = true;
    }
  };
  const unsigned n = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::jthread> pool;
  for (unsigned t = 0; t < n; ++t) pool.emplace_back(worker);
  while (rows.done.load() < height && !stop) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (progress) progress({static_cast<double>(rows.done.load()) / height, "reference"});
    if (cancel && cancel->canceled()) stop = true;
  }
}

// METHOD 7, after every texel's bounce-0 maps: the plan's bounces into shadowed_normal and ao.
void add_exact_bounces(const reference::PreparedMap& map, const BakeSpec& spec, const Plan& plan,
                       const HeightField* albedo, ExactMaps& out) {
  const int w = out.width;
  const double ysign = out.ysign;
  MapImage* c = out.c;
  MapImage* ao = out.ao;
  const Interreflection& ir = *spec.scene->interreflection;
  std::vector<double> rho{ir.albedo};
  if (ir.albedo_map) {
    if (!albedo) throw Error(ErrorCode::internal, "exact bake: no albedo map");
    rho.assign(albedo->values.begin(), albedo->values.end());
  }
  const std::size_t texels = static_cast<std::size_t>(w) * out.height;
  std::vector<reference::Vec3> cv(texels, {0, 0, 0});
  std::vector<double> aov(texels, 0.0);
  for (std::size_t i = 0; i < texels; ++i) {
    if (plan.bounce_c)
      cv[i] = {c->pixels[3 * i], ysign * c->pixels[3 * i + 1], c->pixels[3 * i + 2]};
    if (plan.bounce_ao) aov[i] = ao->pixels[i];
  }
  reference::add_bounces(map, plan.bounces, rho, cv, plan.bounce_ao ? &aov : nullptr);
  // The bounds bounce.cl holds (ao <= 1; with the seed's projection c . N >= 0).
  const bool hold_c = !spec.uses_scene_projection();
  for (std::size_t i = 0; i < texels; ++i) {
    if (plan.bounce_c) {
      reference::Vec3 v = cv[i];
      if (hold_c) {
        const reference::Vec3 nrm =
            reference::normal_at(map, static_cast<int>(i % w), static_cast<int>(i / w));
        const double along = v[0] * nrm[0] + v[1] * nrm[1] + v[2] * nrm[2];
        if (along < 0.0)
          for (int j = 0; j < 3; ++j) v[j] -= along * nrm[j];
      }
      out.put3(c, i, v);
    }
    if (plan.bounce_ao) ao->pixels[i] = static_cast<float>(std::min(aov[i], 1.0));
  }
}

}  // namespace

BakeOutput bake_exact(const HeightField& field, const BakeSpec& spec, const Plan& plan,
                      const ProgressCallback& progress, const CancelToken* cancel,
                      const HeightField* albedo) {
  const auto t0 = Clock::now();
  const reference::Options opt = reference_options(spec, field.width);
  const int w = field.width, h = field.height;

  ExactMaps maps(spec, w, h);
  const reference::PreparedMap map(field, opt);  // once: per-texel calls would redo it
  std::optional<SceneProjection> scene;
  if (plan.accumulates(Accumulator::scene_c)) scene = scene_projection(*spec.scene, opt.directions);
  const TexelInputs in{spec, plan, map, scene};
  bake_rows(
      h,
      [&](int row) {
        for (int col = 0; col < w; ++col) bake_texel(in, maps, col, row);
      },
      progress, cancel);
  check_cancel(cancel);

  const double reference_seconds = seconds_since(t0);
  const auto bounce_t0 = Clock::now();
  if (plan.bounces > 0) {
    if (progress) progress({1.0, "bounce"});
    add_exact_bounces(map, spec, plan, albedo, maps);
    check_cancel(cancel);
  }

  BakeOutput out;
  out.device_id = "cpu-reference";
  out.device_name = "CPU reference (double precision, exact horizons)";
  out.stages.push_back({"reference", reference_seconds});
  if (plan.bounces > 0) out.stages.push_back({"bounce", seconds_since(bounce_t0)});
  // Surface maps: their own double-precision reference (maps.hpp SurfaceKernel).
  for (MapKind kind : plan.surface_maps)
    map_info(kind).surface->reference(field, spec, maps.wanted(kind)->pixels.data());
  out.maps = in_spec_order(spec, std::move(maps.produced));
  return out;
}

const HorizonAlgorithm& exact_algorithm() {
  static const HorizonAlgorithm a{
      Algorithm::exact,
      [](const BakeSpec&, int, int) { return kSecondsPerTexelDirection; },
      [](const BakeSpec&, const Plan&, int, int, int) -> std::uint64_t { return 0; },
      [](const BakeSpec&, const Plan&, int, int, int) -> std::uint64_t { return 0; },
      [](const BakeSpec&, const Plan&, int, int, int) -> std::uint64_t { return 0; },
      [](const BakeSpec&, const Plan&, int, int, int) -> std::uint64_t { return 0; },
      nullptr};
  return a;
}

}  // namespace hbake
