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

}  // namespace

BakeOutput bake_exact(const HeightField& field, const BakeSpec& spec, const Plan& plan,
                      const ProgressCallback& progress, const CancelToken* cancel,
                      const HeightField* albedo) {
  const auto t0 = Clock::now();
  const reference::Options opt = reference_options(spec, field.width);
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
  MapImage* shadow = wanted(MapKind::shadow);
  const std::vector<const DirectionalLight*> lights =
      shadow ? spec.scene->fixed_lights() : std::vector<const DirectionalLight*>{};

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
  std::optional<SceneProjection> scene;
  if (plan.accumulates(Accumulator::scene_c)) scene = scene_projection(*spec.scene, opt.directions);
  auto worker = [&] {
    for (int row; !stop && (row = rows.next.fetch_add(1)) < h;) {
      for (int col = 0; col < w; ++col) {
        const std::size_t i = static_cast<std::size_t>(row) * w + col;
        if (plan.horizon_integrate) {
          const std::vector<double> slopes = reference::horizon_slopes(map, col, row);
          const reference::Vec3 n = reference::normal_at(map, col, row);
          const reference::TexelMaps t =
              reference::integrate_slices(n, slopes, map.options().quadrature);
          put3(normal, i, t.normal);
          put3(c, i,
               scene ? reference::scene_fit(n, t.shadowed_normal, slopes, *scene)
                     : t.shadowed_normal);
          if (ao) ao->pixels[i] = static_cast<float>(t.ao);
          put3(bent, i,
               spec.bent_weighting == BentWeighting::cosine ? t.bent_cosine : t.bent_uniform);
          put_rnm(i, spec.rnm_shadowed ? t.rnm : t.rnm_classic);
        } else if (plan.normals) {
          const reference::Vec3 n = reference::normal_at(map, col, row);
          put3(normal, i, n);
          put3(c, i, n);  // plan.no_shadow: no texel can shadow a light of the scene
          put_rnm(i, reference::rnm_classic(n));
        }
        for (std::size_t l = 0; l < lights.size(); ++l) {
          // plan.no_shadow: every light is wholly visible.
          const double slope = plan.light_shadows
                                   ? reference::horizon_slope(map, col, row, lights[l]->azimuth0)
                                   : -std::numeric_limits<double>::infinity();
          shadow->pixels[i * lights.size() + l] = static_cast<float>(disk_visible_fraction(
              lights[l]->elevation0, lights[l]->sun_radius, std::atan(slope)));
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

  const double reference_seconds = seconds_since(t0);
  const auto bounce_t0 = Clock::now();
  if (plan.bounces > 0) {  // METHOD 7, after every texel's bounce-0 maps
    if (progress) progress({1.0, "bounce"});
    const Interreflection& ir = *spec.scene->interreflection;
    std::vector<double> rho{ir.albedo};
    if (ir.albedo_map) {
      if (!albedo) throw Error(ErrorCode::internal, "exact bake: no albedo map");
      rho.assign(albedo->values.begin(), albedo->values.end());
    }
    const std::size_t texels = static_cast<std::size_t>(w) * h;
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
        put3(c, i, v);
      }
      if (plan.bounce_ao) ao->pixels[i] = static_cast<float>(std::min(aov[i], 1.0));
    }
    check_cancel(cancel);
  }

  BakeOutput out;
  out.device_id = "cpu-reference";
  out.device_name = "CPU reference (double precision, exact horizons)";
  out.stages.push_back({"reference", reference_seconds});
  if (plan.bounces > 0) out.stages.push_back({"bounce", seconds_since(bounce_t0)});
  // Surface maps: their own double-precision reference (maps.hpp SurfaceKernel).
  for (MapKind kind : plan.surface_maps)
    map_info(kind).surface->reference(field, spec, wanted(kind)->pixels.data());
  out.maps = in_spec_order(spec, std::move(produced));
  return out;
}

const HorizonAlgorithm& exact_algorithm() {
  static const HorizonAlgorithm a{
      Algorithm::exact,
      [](const BakeSpec&, int, int) { return kSecondsPerTexelDirection; },
      [](const BakeSpec&, const Plan&, int, int, int) -> std::uint64_t { return 0; },
      [](const BakeSpec&, const Plan&, int, int, int) -> std::uint64_t { return 0; },
      [](const BakeSpec&, const Plan&, int, int, int) -> std::uint64_t { return 0; },
      nullptr};
  return a;
}

}  // namespace hbake
