// Scene-aware bakes (METHOD 9) through the public engine, specs given as JSON: what the scene
// must not change (unoccluded texels, the whole hemisphere, no scene, lights that are not part of
// the fit), the shadowed normal against the brute-force least-squares fit of scene_oracle.hpp
// (ray-cast visibility, no horizons) on the exact CPU path and on the device sweep, and the
// product's claim: inside the scene's light band, max(0, L.c) shades closer to the truth
// V max(0, L.N) than the seed's hemisphere fit does.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include "bake/engine.hpp"
#include "bake/monte_carlo.hpp"
#include "bake/planner.hpp"
#include "bake/reference.hpp"
#include "bake/spec.hpp"
#include "common/error.hpp"
#include "map_checks.hpp"
#include "scene_oracle.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

using nlohmann::json;
using test::kPi;
using test::kRad;
using test::Vec3;

// --- scenes and specs ---------------------------------------------------------------------------

json directional(json elevation, json azimuth = nullptr, json weight = nullptr) {
  json l = {{"type", "directional"}, {"elevation", elevation}};
  if (!azimuth.is_null()) l["azimuth"] = azimuth;
  if (!weight.is_null()) l["weight"] = weight;
  return l;
}

json scene_of(const std::vector<json>& lights, const json& extra = json::object()) {
  json s = json::object();
  s["lights"] = json::array();
  for (const json& l : lights) s["lights"].push_back(l);
  for (const auto& [k, v] : extra.items()) s[k] = v;
  return s;
}

// The product's case: a sun that stays in the -x half of the sky, 25 to 70 degrees up.
json sun_band() {
  return scene_of({directional({25, 70}, {90, 270})});
}
// A narrow domain: M is smallest here, so M^-1 amplifies most.
json narrow() {
  return scene_of({directional({40, 50}, {0, 30})});
}
// Overlapping weights, a range wrapping through 0, a ring, a sky above epsilon.
json mixed() {
  return scene_of({directional({10, 60}, {300, 60}, 2), directional({30, 90}, nullptr, 0.5),
                   json{{"type", "sky"}, {"weight", 0.1}}},
                  {{"epsilon", 0.02}});
}
// Grazing ranges, one weighted 3, and no weight at all outside them.
json grazing() {
  return scene_of({directional({0, 30}, {45, 135}), directional({20, 45}, {90, 180}, 3)},
                  {{"epsilon", 0}});
}

const char* border_name(Borders b) {
  return b == Borders::wrap ? "wrap" : "clamp";
}

// A spec for one algorithm: exact (the CPU reference path), sweep or march, D directions.
json spec_json(Algorithm algorithm, int directions, Borders borders, double depth,
               const json& scene = nullptr,
               const std::vector<std::string>& outputs = {"normal", "shadowed_normal"}) {
  json horizon = {{"algorithm", algorithm_name(algorithm)}, {"directions", directions}};
  if (algorithm == Algorithm::march) horizon["steps"] = 48;
  json s = {{"quality", "custom"},
            {"borders", border_name(borders)},
            {"depth", depth},
            {"horizon", horizon},
            {"outputs", outputs}};
  if (!scene.is_null()) s["scene"] = scene;
  return s;
}

BakeOutput bake(Engine& engine, const HeightField& f, const json& spec) {
  return engine.bake(f, parse_spec(spec));
}

const MapImage& map_named(const BakeOutput& out, const std::string& name) {
  const MapImage* m = test::find_map(out.maps, name);
  if (!m) throw std::runtime_error("map " + name + " missing");
  return *m;
}

Vec3 vec_at(const MapImage& m, std::size_t texel) {
  return {m.pixels[3 * texel], m.pixels[3 * texel + 1], m.pixels[3 * texel + 2]};
}

// A V-shaped groove across the columns, the same in every row: h = |col - mid| / mid.
HeightField groove(int w, int h) {
  return test::make_field(w, h, [w](int c, int) {
    const double mid = (w - 1) / 2.0;
    return static_cast<float>(std::abs(c - mid) / mid);
  });
}

// Texels to check against the brute force: the four corners and two edge texels (the clamp
// border's cases) and interior ones spread over the map.
std::vector<std::pair<int, int>> sample_texels(int w, int h, int interior) {
  std::vector<std::pair<int, int>> t = {{0, 0},         {w - 1, 0}, {0, h - 1},
                                        {w - 1, h - 1}, {w / 2, 0}, {0, h / 2}};
  for (int i = 0; i < interior; ++i) t.push_back({(7 * i + 3) % w, (5 * i + 2) % h});
  return t;
}

std::vector<test::BruteFit> brute_fits(const HeightField& f, const reference::Options& opt,
                                       const std::vector<std::pair<int, int>>& texels,
                                       const test::OracleScene& scene, int azimuths) {
  std::vector<test::BruteFit> fits(texels.size());
  const unsigned n = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < n; ++t)
    pool.emplace_back([&, t] {
      for (std::size_t i = t; i < texels.size(); i += n)
        fits[i] = test::brute_force_fit(f, opt, texels[i].first, texels[i].second, scene, azimuths);
    });
  for (auto& th : pool) th.join();
  return fits;
}

struct Algo {
  Algorithm algorithm;
  int directions;
};
const Algo kAlgorithms[] = {{Algorithm::exact, 64}, {Algorithm::sweep, 64}, {Algorithm::march, 32}};

// --- what a scene must not change -------------------------------------------------------------

// METHOD 9: "an unoccluded texel still gives exactly its normal, since F = L.N is then linear and
// fitted exactly" (c_seed = N and nothing occluded in any band, so c = M^-1 M N). Any scene,
// every algorithm: |c - N| <= 1e-6 (float32, METHOD 4), or, where the algorithm's no-scene bake
// of the same map is not that exact (the sweep on a tilted plane: float rounding of its hull,
// 8e-5 here), no more than that bake's own |c_seed - N| + 1e-6. The scene cannot make it worse:
// c - N = -A (N - c_seed) - C O, A = base (2 pi / 3) M^-1 is symmetric with eigenvalues in
// (0, 1] (M >= base (2 pi / 3) I), and O ~ (angle error)^2 since omega.N vanishes at the tangent
// plane.
TEST(SceneBake, UnoccludedTexelsGiveTheirNormalForAnyScene) {
  Engine engine;
  struct Case {
    const char* name;
    HeightField field;
    Borders borders;
  };
  const Case cases[] = {
      {"flat wrap", test::flat(12, 10), Borders::wrap},
      {"flat clamp", test::flat(12, 10), Borders::clamp},
      // Slope per texel 0.004 * 0.3 * 40 = 0.048 and 0.084 (device_exact_test.cpp).
      {"tilted plane clamp", test::plane(40, 24, 0.1f, 0.004f, 0.007f), Borders::clamp},
  };
  // Largest |c - N| over the map.
  auto distance = [](const BakeOutput& out) {
    const MapImage& n = map_named(out, "normal");
    const MapImage& c = map_named(out, "shadowed_normal");
    double worst = 0;
    for (std::size_t t = 0; 3 * t < n.pixels.size(); ++t) {
      const Vec3 a = vec_at(n, t), b = vec_at(c, t);
      worst = std::max(worst, std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]));
    }
    return worst;
  };
  for (const Case& k : cases)
    for (const Algo& a : kAlgorithms) {
      const double seed =
          distance(bake(engine, k.field, spec_json(a.algorithm, a.directions, k.borders, 0.3)));
      const double tol = std::max(1e-6, seed + 1e-6);
      for (const json& scene : {sun_band(), narrow(), mixed(), grazing()}) {
        SCOPED_TRACE(std::string(k.name) + " " + algorithm_name(a.algorithm) + " " + scene.dump());
        EXPECT_LE(distance(bake(engine, k.field,
                                spec_json(a.algorithm, a.directions, k.borders, 0.3, scene))),
                  tol);
      }
    }
}

// METHOD 9: no scene means the domain is the upper hemisphere, the seed's projection. A scene
// whose one range is that hemisphere (any spelling, any epsilon, a sky no brighter) is the same
// bake: every map bit for bit.
TEST(SceneBake, WholeHemisphereRangeGivesTheNoSceneMaps) {
  Engine engine;
  const HeightField f = test::noise(24, 20, 8);
  const std::vector<std::string> outputs = {"normal", "shadowed_normal", "ao", "bent_normal"};
  const json whole[] = {
      scene_of({directional({0, 90})}),
      scene_of({directional({0, 90}, {0, 360})}),
      scene_of({directional({0, 90}, {-180, 180}, 1)}, {{"epsilon", 0.2}}),
      scene_of({directional({0, 90}), json{{"type", "sky"}, {"weight", 0.5}}}),
  };
  for (Borders b : {Borders::wrap, Borders::clamp})
    for (const Algo& a : kAlgorithms) {
      const auto plain =
          bake(engine, f, spec_json(a.algorithm, a.directions, b, 0.08, nullptr, outputs));
      for (const json& scene : whole) {
        SCOPED_TRACE(std::string(border_name(b)) + " " + algorithm_name(a.algorithm) + " " +
                     scene.dump());
        const auto out =
            bake(engine, f, spec_json(a.algorithm, a.directions, b, 0.08, scene, outputs));
        ASSERT_EQ(out.maps.size(), plain.maps.size());
        for (std::size_t m = 0; m < out.maps.size(); ++m)
          EXPECT_EQ(out.maps[m].pixels, plain.maps[m].pixels) << out.maps[m].name;
      }
    }
}

// No scene gives today's maps: "scene": null is no scene (bit for bit), and the exact path is the
// reference's METHOD 1 shadowed normal rounded to float (1e-6, hard_cases_test.cpp's exact
// tolerance).
TEST(SceneBake, NoSceneGivesTodaysMaps) {
  Engine engine;
  const HeightField f = test::noise(20, 16, 4);
  for (Borders b : {Borders::wrap, Borders::clamp}) {
    SCOPED_TRACE(border_name(b));
    for (const Algo& a : kAlgorithms) {
      json with_null = spec_json(a.algorithm, a.directions, b, 0.08);
      with_null["scene"] = nullptr;
      const auto x = bake(engine, f, spec_json(a.algorithm, a.directions, b, 0.08));
      const auto y = bake(engine, f, with_null);
      for (std::size_t m = 0; m < x.maps.size(); ++m)
        EXPECT_EQ(x.maps[m].pixels, y.maps[m].pixels) << algorithm_name(a.algorithm);
    }
    const auto out = bake(engine, f, spec_json(Algorithm::exact, 256, b, 0.08));
    reference::Options opt;
    opt.borders = b;
    opt.depth = 0.08;
    opt.directions = 256;
    const auto ref = test::reference_images(reference::bake_all(f, opt));
    EXPECT_LE(test::map_error(map_named(out, "shadowed_normal"), ref.c).max, 1e-6);
    EXPECT_LE(test::map_error(map_named(out, "normal"), ref.normal).max, 1e-6);
  }
}

// Lights that are not ranges are not part of the fit. A sky alone, or fixed lights alone, leave
// w = base everywhere: M = base (2 pi / 3) I, b = base (2 pi / 3) c_seed, so c = c_seed; and fixed
// lights added to a scene with a range change nothing. Float rounding only (2e-6).
TEST(SceneBake, SkyAndFixedLightsAreNotPartOfTheFit) {
  Engine engine;
  const HeightField f = test::noise(20, 16, 5);
  const json fixed = directional(45, 180), fixed2 = directional(10, 20),
             fixed3 = directional(60, -90);
  for (Borders b : {Borders::wrap, Borders::clamp})
    for (const Algo& a : kAlgorithms) {
      SCOPED_TRACE(std::string(border_name(b)) + " " + algorithm_name(a.algorithm));
      auto c_of = [&](const json& scene) -> MapImage {
        return map_named(bake(engine, f, spec_json(a.algorithm, a.directions, b, 0.08, scene)),
                         "shadowed_normal");
      };
      const MapImage seed = c_of(nullptr);
      for (const json& scene :
           {scene_of({json{{"type", "sky"}}}), scene_of({json{{"type", "sky"}, {"weight", 3}}}),
            scene_of({fixed, fixed2}), scene_of({fixed, json{{"type", "sky"}, {"weight", 0.5}}})})
        EXPECT_LE(test::map_error(c_of(scene), seed.pixels).max, 2e-6) << scene.dump();
      // A march bounded by the lowest light (METHOD 9) searches farther once a fixed light sits
      // lower than every range, which moves the base term (weight epsilon): by design, so the
      // march is left out of this comparison.
      if (a.algorithm == Algorithm::march) continue;
      for (const json& scene : {sun_band(), mixed()}) {
        json with_fixed = scene;
        for (const json& l : {fixed, fixed2, fixed3}) with_fixed["lights"].push_back(l);
        EXPECT_LE(test::map_error(c_of(with_fixed), c_of(scene).pixels).max, 2e-6)
            << with_fixed.dump();
      }
    }
}

// --- against the brute-force fit ---------------------------------------------------------------

struct FitCase {
  std::string name;
  HeightField field;
  Borders borders;
  double depth;
};

void PrintTo(const FitCase& c, std::ostream* os) {
  *os << c.name;
}

std::string case_name(const ::testing::TestParamInfo<FitCase>& info) {
  return info.param.name;
}

struct Comparison {
  double max = 0, rms = 0;            // |c_bake - c_fit| per component
  double moved = 0;                   // max |c_fit - c_seed|: how far the scene moves c
  double seed_max = 0, seed_rms = 0;  // the same bake's algorithm without a scene vs c_seed
};

// Bakes `scene` with `spec`, fits by brute force at sample texels, and compares; `without` is
// the same spec's bake without a scene, compared with the oracle's c_seed.
Comparison compare_with_fit(Engine& engine, const FitCase& k, const json& spec,
                            const BakeOutput& without, const json& scene, int azimuths) {
  json with_scene = spec;
  with_scene["scene"] = scene;
  const auto with = bake(engine, k.field, with_scene);
  reference::Options opt;
  opt.borders = k.borders;
  opt.depth = k.depth;
  const auto texels = sample_texels(k.field.width, k.field.height, 6);
  const auto fits = brute_fits(k.field, opt, texels, test::oracle_scene(scene), azimuths);
  // METHOD 9, no shadow possible: when the map's steepest slope cannot reach the scene's lowest
  // light, nothing searches for horizons and c is the normal, exact for every light of the scene
  // (the fit's epsilon term then assumes nothing is shadowed either).
  const bool no_shadow =
      plan_bake(parse_spec(with_scene), surface_facts(k.field, k.depth, k.borders)).no_shadow;
  Comparison cmp;
  for (std::size_t i = 0; i < texels.size(); ++i) {
    EXPECT_EQ(fits[i].monotonicity_violations, 0);
    const std::size_t t =
        static_cast<std::size_t>(texels[i].second) * k.field.width + texels[i].first;
    const Vec3 c = vec_at(map_named(with, "shadowed_normal"), t);
    const Vec3 c0 = vec_at(map_named(without, "shadowed_normal"), t);
    const Vec3 expected =
        no_shadow ? reference::normal_at(k.field, opt, texels[i].first, texels[i].second)
                  : fits[i].c;
    for (int a = 0; a < 3; ++a) {
      const double d = std::abs(c[a] - expected[a]), d0 = std::abs(c0[a] - fits[i].seed[a]);
      cmp.max = std::max(cmp.max, d);
      cmp.rms += d * d;
      cmp.seed_max = std::max(cmp.seed_max, d0);
      cmp.seed_rms += d0 * d0;
      cmp.moved = std::max(cmp.moved, std::abs(fits[i].c[a] - fits[i].seed[a]));
    }
  }
  cmp.rms = std::sqrt(cmp.rms / (3.0 * texels.size()));
  cmp.seed_rms = std::sqrt(cmp.seed_rms / (3.0 * texels.size()));
  std::printf("%-14s %-60.60s max %.2e rms %.2e (no scene: max %.2e rms %.2e; moves c %.3f)%s\n",
              k.name.c_str(), scene.dump().c_str(), cmp.max, cmp.rms, cmp.seed_max, cmp.seed_rms,
              cmp.moved, no_shadow ? " [no shadow possible: c = N]" : "");
  return cmp;
}

class SceneExactFit : public ::testing::TestWithParam<FitCase> {};

// The exact path (exact horizons, double, D = 512) against the brute-force fit. Error budget:
// the oracle's midpoint rule over 360 azimuths on horizons with kinks, <= 7e-5 (360 vs 1440
// azimuths on such maps); D = 512 against the limit, ~4e-5 (the slice form with exact horizons at
// D = 512 vs the oracle at 1440: <= 3.6e-5, on these scenes, including the narrow and the
// epsilon-0 ones where M^-1 amplifies most); float32 output 1e-7. Tolerance 3e-4. The scenes move
// c by 0.1 to 0.6, so a fit over the wrong domain cannot pass.
TEST_P(SceneExactFit, MatchesTheBruteForceFit) {
  Engine engine;
  const FitCase& k = GetParam();
  const json spec = spec_json(Algorithm::exact, 512, k.borders, k.depth);
  const BakeOutput without = bake(engine, k.field, spec);
  for (const json& scene : {sun_band(), narrow(), mixed(), grazing()}) {
    SCOPED_TRACE(scene.dump());
    const Comparison c = compare_with_fit(engine, k, spec, without, scene, 360);
    EXPECT_LT(c.seed_max, 3e-4);  // control: the no-scene exact path is the oracle's c_seed
    EXPECT_LT(c.max, 3e-4);
    EXPECT_GT(c.moved, 10 * 3e-4);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Maps, SceneExactFit,
    ::testing::Values(FitCase{"noise_clamp", test::noise(20, 16, 21), Borders::clamp, 0.08},
                      FitCase{"noise_wrap", test::noise(20, 16, 21), Borders::wrap, 0.08},
                      FitCase{"groove_clamp", groove(24, 16), Borders::clamp, 0.3},
                      FitCase{"groove_wrap", groove(24, 16), Borders::wrap, 0.3}),
    case_name);

class SceneSweepFit : public ::testing::TestWithParam<FitCase> {};

// The device sweep at 64 directions against the brute-force fit. The sweep's horizons are exact
// on its lines and first order in the relief per texel between them (hard_cases_test.cpp), and
// 64 azimuths add the quadrature error of METHOD 4; on these maps its no-scene c is within max
// 4.4e-3, rms 1.2e-3 of the oracle's c_seed (measured; checked here as the control: < 8e-3,
// < 3e-3). The scene's
// fit carries the same horizon errors through M^-1: the sweep's own horizons at 64 azimuths,
// passed through the slice form of bake/scene.hpp in double, were within max 9.8e-3 (the groove
// at a clamp corner, the mixed scene), rms 3.1e-3 of the oracle for these scenes. Tolerances max
// 2e-2, rms 5e-3, about twice that. Here the scenes move c by 0.056 to 0.25 (more than twice the
// max tolerance, checked; and 10x the rms tolerance), so a bake that ignores the scene fails. The
// grazing epsilon-0 scene is left to the exact path: there M^-1 multiplies the sweep's horizon
// errors by ~7.
TEST_P(SceneSweepFit, MatchesTheBruteForceFit) {
  Engine engine;
  const FitCase& k = GetParam();
  const json spec = spec_json(Algorithm::sweep, 64, k.borders, k.depth);
  const BakeOutput without = bake(engine, k.field, spec);
  for (const json& scene : {sun_band(), narrow(), mixed()}) {
    SCOPED_TRACE(scene.dump());
    const Comparison c = compare_with_fit(engine, k, spec, without, scene, 360);
    EXPECT_LT(c.seed_max, 8e-3);  // control: today's maps
    EXPECT_LT(c.seed_rms, 3e-3);
    EXPECT_LT(c.max, 2e-2);
    EXPECT_LT(c.rms, 5e-3);
    EXPECT_GT(c.moved, 2 * 2e-2);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Maps, SceneSweepFit,
    ::testing::Values(FitCase{"bumps_clamp", test::bumps(32, 32), Borders::clamp, 0.2},
                      FitCase{"bumps_wrap", test::bumps(32, 32), Borders::wrap, 0.2},
                      FitCase{"groove_clamp", groove(24, 16), Borders::clamp, 0.3},
                      FitCase{"groove_wrap", groove(24, 16), Borders::wrap, 0.3}),
    case_name);

// --- the product's claim -----------------------------------------------------------------------

struct ShadingCase {
  std::string name;
  Algorithm algorithm;
  int directions;
};

void PrintTo(const ShadingCase& c, std::ostream* os) {
  *os << c.name;
}

class SceneShading : public ::testing::TestWithParam<ShadingCase> {};

// Lit by the sun band (elevation [25, 70], azimuth [90, 270]), max(0, L.c) of the scene's bake is
// closer to the ground truth V(L) max(0, L.N) (V by ray casting, METHOD 5's ground truth) than
// that of the seed's bake, in RMS over every texel of a noise map and a grid of lights uniform in
// solid angle over the band (4 steps in sin(elevation) x 12 in azimuth, at cell midpoints).
// The fit minimises this error over the band (without the clamp, which only lowers it where
// L.c < 0 <= F), up to the epsilon-weighted rest of the hemisphere, so the scene's bake must do
// clearly better: asserted at least 10% lower. For scale: the seed's c shades this band worse
// than the classic normal map (0.103 vs 0.100 clamp, 0.111 vs 0.108 wrap, measured today), and
// the slice form of bake/scene.hpp with exact horizons, or with the sweep's, gave 0.075 and
// 0.082, about 26% below the seed.
TEST_P(SceneShading, SunBandShadesBetterInItsBand) {
  Engine engine;
  const ShadingCase& sc = GetParam();
  const HeightField f = test::noise(24, 24, 11);
  const double depth = 0.05;
  std::vector<Vec3> lights;
  const double z0 = std::sin(25 * kRad), z1 = std::sin(70 * kRad);
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 12; ++j)
      lights.push_back(
          test::direction(std::asin(z0 + (i + 0.5) / 4 * (z1 - z0)), (90 + (j + 0.5) * 15) * kRad));
  for (Borders b : {Borders::clamp, Borders::wrap}) {
    SCOPED_TRACE(border_name(b));
    const json spec = spec_json(sc.algorithm, sc.directions, b, depth);
    json scene_spec = spec;
    scene_spec["scene"] = sun_band();
    const auto seed = bake(engine, f, spec), scene = bake(engine, f, scene_spec);
    const MapImage& n = map_named(seed, "normal");
    const MapImage& c0 = map_named(seed, "shadowed_normal");
    const MapImage& c1 = map_named(scene, "shadowed_normal");
    reference::Options opt;
    opt.borders = b;
    opt.depth = depth;
    double e0 = 0, e1 = 0, en = 0;
    for (int row = 0; row < f.height; ++row)
      for (int col = 0; col < f.width; ++col) {
        const std::size_t t = static_cast<std::size_t>(row) * f.width + col;
        const Vec3 nn = vec_at(n, t), s0 = vec_at(c0, t), s1 = vec_at(c1, t);
        for (const Vec3& l : lights) {
          const double truth =
              monte_carlo::ray_blocked(f, opt, col, row, l) ? 0.0 : std::max(0.0, test::dot(l, nn));
          e0 += std::pow(std::max(0.0, test::dot(l, s0)) - truth, 2);
          e1 += std::pow(std::max(0.0, test::dot(l, s1)) - truth, 2);
          en += std::pow(std::max(0.0, test::dot(l, nn)) - truth, 2);
        }
      }
    const double count = static_cast<double>(f.values.size() * lights.size());
    e0 = std::sqrt(e0 / count);
    e1 = std::sqrt(e1 / count);
    en = std::sqrt(en / count);
    std::printf("%s %s: in-band rms shading error: scene %.4f, seed %.4f, classic normal %.4f\n",
                sc.name.c_str(), border_name(b), e1, e0, en);
    EXPECT_LT(e1, 0.9 * e0);
  }
}

INSTANTIATE_TEST_SUITE_P(Algorithms, SceneShading,
                         ::testing::Values(ShadingCase{"exact", Algorithm::exact, 256},
                                           ShadingCase{"sweep", Algorithm::sweep, 32}),
                         [](const auto& info) { return info.param.name; });

// --- fixed lights: the shadow map -------------------------------------------------------------

// The visible fraction of a disk by counting points of a fine grid over it (independent of the
// closed-form segment area the engine uses): centre elevation e, radius r, horizon h, radians.
double disk_fraction_by_counting(double e, double r, double h) {
  if (r == 0) return e > h ? 1.0 : 0.0;
  int inside = 0, above = 0;
  const int n = 400;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double x = -1 + (i + 0.5) * 2.0 / n, y = -1 + (j + 0.5) * 2.0 / n;
      if (x * x + y * y > 1) continue;
      ++inside;
      if (e + r * y > h) ++above;
    }
  return static_cast<double>(above) / inside;
}

const json kSuns = scene_of(
    {directional(20, 135),
     json{{"type", "directional"}, {"elevation", 35}, {"azimuth", 300}, {"sun_radius", 2}}});

// The exact path's shadow map is, per fixed light, the fraction of its disk above the
// reference's exact horizon toward the light's azimuth (channels in the order listed).
TEST(SceneShadow, ExactPathIsTheExactHorizonAtEachLightsAzimuth) {
  Engine engine;
  const double deg = std::numbers::pi / 180;
  for (Borders b : {Borders::wrap, Borders::clamp}) {
    const HeightField f = test::noise(24, 20, 9);
    const auto out = bake(engine, f, spec_json(Algorithm::exact, 64, b, 0.08, kSuns, {"shadow"}));
    const MapImage& m = map_named(out, "shadow");
    ASSERT_EQ(m.channel_names, (std::vector<std::string>{"s00", "s01"}));
    reference::Options opt;
    opt.borders = b;
    opt.depth = 0.08;
    const double lights[2][3] = {{20 * deg, 135 * deg, 0.27 * deg}, {35 * deg, 300 * deg, 2 * deg}};
    double lit = 0, worst = 0;
    for (int row = 0; row < f.height; ++row)
      for (int col = 0; col < f.width; ++col)
        for (int l = 0; l < 2; ++l) {
          const double h = std::atan(reference::horizon_slope(f, opt, col, row, lights[l][1]));
          const double expected = disk_fraction_by_counting(lights[l][0], lights[l][2], h);
          const double got = m.pixels[(static_cast<std::size_t>(row) * f.width + col) * 2 + l];
          worst = std::max(worst, std::abs(got - expected));
          lit += expected;
        }
    EXPECT_LT(worst, 2e-3) << border_name(b);  // the counting grid's resolution
    EXPECT_GT(lit, 0.2 * 2 * f.width * f.height) << "some light must be seen";
    EXPECT_LT(lit, 0.98 * 2 * f.width * f.height) << "and some shadowed";
  }
}

// The device passes against the exact path: the same visibility but where the horizon lies within
// a disk's width of the light (the sweep's and the march's horizons differ from the exact ones
// there), on few texels. Measured on this noise (48x40, depth 0.08): sweep mean 0.012-0.013 and
// under 2 % of texel-lights off by more than 0.5; march (256 steps) mean 0.04.
TEST(SceneShadow, DeviceAlgorithmsAgreeWithTheExactPath) {
  Engine engine;
  const HeightField f = test::noise(48, 40, 3);
  for (Borders b : {Borders::wrap, Borders::clamp}) {
    const auto exact = bake(engine, f, spec_json(Algorithm::exact, 64, b, 0.08, kSuns, {"shadow"}));
    for (Algorithm a : {Algorithm::sweep, Algorithm::march}) {
      json spec = spec_json(a, 32, b, 0.08, kSuns, {"shadow"});
      if (a == Algorithm::march) spec["horizon"]["steps"] = 256;
      const auto out = bake(engine, f, spec);
      const auto err = test::map_error(map_named(out, "shadow"), map_named(exact, "shadow").pixels);
      std::size_t off = 0;
      const auto& p = map_named(out, "shadow").pixels;
      const auto& q = map_named(exact, "shadow").pixels;
      for (std::size_t i = 0; i < p.size(); ++i) off += std::abs(p[i] - q[i]) > 0.5 ? 1 : 0;
      SCOPED_TRACE(std::string(border_name(b)) + " " + algorithm_name(a));
      EXPECT_LT(err.mean, a == Algorithm::sweep ? 0.02 : 0.05);
      EXPECT_LT(static_cast<double>(off) / p.size(), a == Algorithm::sweep ? 0.02 : 0.06);
    }
  }
}

// Lights above every slope of the map: no horizon is searched, and every light is wholly seen.
// A shadow map without fixed lights is refused naming the output.
TEST(SceneShadow, UnshadowableLightsAreWhollySeenWithoutASearch) {
  Engine engine;
  const auto out = bake(engine, test::bumps(32, 32),
                        spec_json(Algorithm::sweep, 32, Borders::wrap, 0.001, kSuns, {"shadow"}));
  EXPECT_EQ(out.chunks, 0);
  for (float v : map_named(out, "shadow").pixels) ASSERT_EQ(v, 1.0f);
  try {
    parse_spec({{"outputs", {"normal", "shadow"}}});
    ADD_FAILURE() << "a shadow map without a scene was accepted";
  } catch (const hbake::Error& e) {
    EXPECT_EQ(e.field(), "outputs[1]");
  }
}

// The bounded search (METHOD 9) changes where each search ends, never a horizon at or above the
// lowest light: with epsilon 0 the fit reads only those, so the march bounded by the global
// bound, by each texel's local one (search_bound.hpp) and not bounded at all (a fixed light on
// the horizon turns the bound off and, with epsilon 0, changes nothing else: fixed lights are
// not part of the fit) give the same maps bit for bit, on a map with a tall peak, on noise and
// on terraces, both borders.
TEST(SceneBake, BoundedSearchKeepsEveryHorizonAboveTheLowestLight) {
  const HeightField peak = test::make_field(96, 80, [](int c, int r) {
    const double d = std::hypot(c - 70.0, r - 20.0);
    return static_cast<float>(0.1 * test::noise(96, 80, 5).at(c, r) + std::max(0.0, 1.0 - d / 6.0));
  });
  const HeightField terraces = test::make_field(
      64, 64, [](int c, int r) { return static_cast<float>((c / 16 + r / 21) % 3) / 2.0f; });
  EngineOptions global_only;
  global_only.local_search_bound = false;
  Engine local("cpu"), global("cpu", global_only);
  const json band = directional({25, 70}, {90, 270});
  const std::vector<std::pair<std::string, HeightField>> maps = {
      {"peak", peak}, {"noise", test::noise(64, 48, 8)}, {"terraces", terraces}};
  for (const auto& [name, f] : maps)
    for (Borders borders : {Borders::wrap, Borders::clamp}) {
      SCOPED_TRACE(name + " " + border_name(borders));
      const json bounded =
          spec_json(Algorithm::march, 32, borders, 0.15, scene_of({band}, {{"epsilon", 0}}));
      const json full = spec_json(Algorithm::march, 32, borders, 0.15,
                                  scene_of({band, directional(0, 0)}, {{"epsilon", 0}}));
      ASSERT_GT(plan_bake(parse_spec(bounded)).search_slope, 0.4);
      ASSERT_EQ(plan_bake(parse_spec(full)).search_slope, -INFINITY);
      const auto a = map_named(bake(local, f, bounded), "shadowed_normal").pixels;
      EXPECT_EQ(a, map_named(bake(global, f, bounded), "shadowed_normal").pixels);
      EXPECT_EQ(a, map_named(bake(local, f, full), "shadowed_normal").pixels);
    }
}

}  // namespace
}  // namespace hbake
