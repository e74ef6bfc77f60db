// The hard-case catalog (METHOD 8, docs/numerics.md): generated height maps that break naive
// bakers, baked by every horizon algorithm (sweep, march, exact). For each: no NaN/Inf in any
// output, |c| <= 1, c.N >= 0, 0 <= ao <= 1 (map_checks.hpp), and agreement with the CPU
// reference (exact horizons, double) within the case's stated tolerance for the algorithm. The
// device march uses sub-texel uniform steps here (range / steps <= 0.5 texel), so its tolerance
// measures the march's sampling of the bilinear surface, not a coarse preset; the sweep's
// measures its sampling between lines; the exact path is the reference itself, in float.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <numbers>
#include <string>
#include <tuple>
#include <vector>

#include "algorithm_params.hpp"
#include "bake/engine.hpp"
#include "bake/reference.hpp"
#include "common/error.hpp"
#include "map_checks.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

constexpr int kDirections = 32;

// Stated tolerances, |baked - reference| on every component of c and on ao (max over texels,
// mean over texels), per relief class and algorithm (docs/numerics.md, "Catalog tolerances",
// with the measured values). fine: gentle relief (depth < 0.1); steep: cliffs, spikes, ridges,
// checkerboards up to depth 1; extreme: depth 1e3 (horizons within a degree of the zenith).
//  - march: its samples lie on the bilinear surface, so its horizons are below the exact suprema
//    by a first-order error that grows with the relief per texel (single texels near an edge
//    differ by up to ~0.15 where a sample misses a vertex; at depth 1e3 a missed peak changes one
//    texel's ao a lot).
//  - sweep: exact on each line; a texel between two lines sees their horizon points, whose
//    profiles lie up to a texel across the azimuth from its own ray: also first order in the
//    relief per texel. Worst beside one-texel features and edges (the diagonal trench at depth
//    1: 0.28 in ao), and at clamp borders, where one of the two lines is off the map.
//  - exact: the engine's exact path is the reference itself, rounded to float.
struct Tolerance {
  double max, mean;
};
enum class Relief { fine, steep, extreme };
const char* const kReliefNames[] = {"fine", "steep", "extreme"};

Tolerance tolerance(Algorithm a, Relief r) {
  switch (a) {
    case Algorithm::march:
      return r == Relief::fine    ? Tolerance{5e-3, 1e-3}
             : r == Relief::steep ? Tolerance{0.15, 0.04}
                                  : Tolerance{0.6, 0.06};
    case Algorithm::sweep:
      return r == Relief::fine    ? Tolerance{1e-2, 1e-3}
             : r == Relief::steep ? Tolerance{0.3, 0.04}
                                  : Tolerance{0.6, 0.08};
    case Algorithm::exact:
      return {1e-6, 1e-7};
  }
  return {0.0, 0.0};
}

Relief relief_of(double depth) {
  return depth < 0.1 ? Relief::fine : depth <= 1.0 ? Relief::steep : Relief::extreme;
}

struct HardCase {
  std::string name;
  HeightField field;
  Borders borders;
  double depth;
  Relief relief;
};

BakeSpec spec_for(const HardCase& k, Algorithm algorithm) {
  BakeSpec s;
  s.outputs = {MapKind::normal, MapKind::shadowed_normal, MapKind::ao, MapKind::bent_normal};
  s.borders = k.borders;
  s.depth = k.depth;
  s.quality = Quality::custom;
  s.horizon.algorithm = algorithm;
  s.horizon.directions = kDirections;
  // March: uniform steps of <= 0.5 texel over the whole range (wrap: two tile lengths).
  const int longest = std::max(k.field.width, k.field.height);
  s.horizon.steps = std::max(8, 4 * 2 * longest);
  return s;
}

HeightField cliff(int n) {
  return test::make_field(n, n, [n](int c, int) { return c < n / 2 ? 0.0f : 1.0f; });
}
HeightField spike(int n) {
  return test::make_field(n, n,
                          [n](int c, int r) { return c == n / 2 && r == n / 3 ? 1.0f : 0.0f; });
}
HeightField ridge(int n, bool diagonal, bool trench) {
  return test::make_field(n, n, [=](int c, int r) {
    const bool on = diagonal ? c == r : c == n / 2;
    return (on != trench) ? 1.0f : 0.0f;
  });
}
HeightField terraces(int n) {  // a smooth dome quantised to 8 bits, then to 12 levels
  return test::make_field(n, n, [n](int c, int r) {
    const double x = (c - n / 2.0) / n, y = (r - n / 2.0) / n;
    const double h = std::max(0.0, 1.0 - 3.0 * (x * x + y * y));
    return static_cast<float>(std::floor(std::round(h * 255.0) / 255.0 * 12.0) / 12.0);
  });
}
// A smooth periodic hill, symmetric about its one highest texel (n/2, n/2).
HeightField single_maximum(int n) {
  return test::make_field(n, n, [n](int c, int r) {
    const double x = 2 * std::numbers::pi * c / n, y = 2 * std::numbers::pi * r / n;
    return static_cast<float>(0.25 * (2.0 - std::cos(x) - std::cos(y)));
  });
}
HeightField checkerboard(int w, int h) {
  return test::make_field(w, h, [](int c, int r) { return (c + r) % 2 ? 1.0f : 0.0f; });
}

std::vector<HardCase> catalog() {
  std::vector<HardCase> k;
  for (double depth : {1e-3, 0.05, 1.0, 1e3}) {
    const Relief r = relief_of(depth);
    k.push_back({"cliff depth " + std::to_string(depth), cliff(24), Borders::wrap, depth, r});
    k.push_back(
        {"cliff clamp depth " + std::to_string(depth), cliff(24), Borders::clamp, depth, r});
  }
  for (double depth : {0.05, 1.0}) {
    const std::string at = " depth " + std::to_string(depth);
    k.push_back({"spike" + at, spike(24), Borders::wrap, depth, Relief::steep});
    k.push_back({"ridge" + at, ridge(24, false, false), Borders::wrap, depth, Relief::steep});
    k.push_back({"trench" + at, ridge(24, false, true), Borders::wrap, depth, Relief::steep});
    k.push_back(
        {"diagonal ridge" + at, ridge(24, true, false), Borders::wrap, depth, Relief::steep});
    k.push_back(
        {"diagonal trench" + at, ridge(24, true, true), Borders::clamp, depth, Relief::steep});
  }
  k.push_back({"8-bit terraces", terraces(32), Borders::clamp, 0.3, Relief::steep});
  k.push_back({"single maximum", single_maximum(24), Borders::wrap, 0.2, Relief::fine});
  k.push_back({"checkerboard", checkerboard(16, 16), Borders::wrap, 0.05, Relief::steep});
  k.push_back({"checkerboard odd", checkerboard(15, 9), Borders::clamp, 0.5, Relief::steep});
  for (double depth : {1e-6, 1e-3, 1.0, 1e3})
    k.push_back({"noise depth " + std::to_string(depth), test::noise(20, 20, 5), Borders::wrap,
                 depth, relief_of(depth)});
  for (auto [w, h] : {std::pair{1, 1}, {1, 9}, {9, 1}, {3, 5}, {37, 23}})
    for (Borders b : {Borders::wrap, Borders::clamp})
      k.push_back({"size " + std::to_string(w) + "x" + std::to_string(h) +
                       (b == Borders::wrap ? " wrap" : " clamp"),
                   test::noise(w, h, 9), b, 0.2, Relief::steep});
  // Grazing horizons: deep narrow wells, every horizon within a few degrees of the zenith.
  k.push_back({"grazing", test::noise(16, 16, 2), Borders::wrap, 1e3, Relief::extreme});
  return k;
}

// An algorithm, and the launch policy's branch it runs under (work_groups.hpp): automatic (this
// device's own, the CPU one on PoCL) or forced to the GPU's (lanes 1, the runtime's work-groups,
// warp-sized sweep groups, GPU chunking and sweep scratch: issue 27 item 4), against the same
// references and tolerances.
struct HardCaseRun {
  Algorithm algorithm;
  LaunchPolicy policy = LaunchPolicy::automatic;
};
void PrintTo(const HardCaseRun& r, std::ostream* os) {
  *os << algorithm_name(r.algorithm);
}
std::string run_name(const ::testing::TestParamInfo<HardCaseRun>& info) {
  return algorithm_name(info.param.algorithm);
}

class HardCases : public ::testing::TestWithParam<HardCaseRun> {
 protected:
  Algorithm algorithm() const { return GetParam().algorithm; }
  Engine engine() const { return Engine("any", EngineOptions{.policy = GetParam().policy}); }
};

TEST_P(HardCases, EveryCaseIsSoundAndAgreesWithTheReference) {
  const Algorithm algorithm = this->algorithm();
  Engine engine = this->engine();
  const bool gpu = GetParam().policy == LaunchPolicy::gpu;
  if (gpu) {
    EXPECT_EQ(engine.lanes(), 1);  // the GPU branch's lane width, whatever the device
  }
  struct Worst {
    double max = 0, mean = 0;
    std::string max_case;
  } worst[3];
  for (const HardCase& k : catalog()) {
    SCOPED_TRACE(k.name);
    const BakeSpec spec = spec_for(k, algorithm);
    const BakeOutput out = engine.bake(k.field, spec);
    ASSERT_TRUE(test::maps_are_sound(out.maps));

    reference::Options opt;
    opt.borders = k.borders;
    opt.depth = k.depth;
    opt.directions = kDirections;
    const auto ref = reference::bake_all(k.field, opt);
    const auto images = test::reference_images(ref);
    const auto ec = test::map_error(*test::find_map(out.maps, "shadowed_normal"), images.c);
    const auto ea = test::map_error(*test::find_map(out.maps, "ao"), images.ao);
    const auto en = test::map_error(*test::find_map(out.maps, "normal"), images.normal);
    const Tolerance tol = tolerance(algorithm, k.relief);
    EXPECT_LE(en.max, 1e-5);  // normals: float rounding only
    EXPECT_LE(ec.max, tol.max);
    EXPECT_LE(ec.mean, tol.mean);
    EXPECT_LE(ea.max, tol.max);
    EXPECT_LE(ea.mean, tol.mean);
    Worst& w = worst[static_cast<int>(k.relief)];
    if (std::max(ec.max, ea.max) > w.max) w.max_case = k.name;
    w.max = std::max({w.max, ec.max, ea.max});
    w.mean = std::max({w.mean, ec.mean, ea.mean});
  }
  for (int r = 0; r < 3; ++r) {
    const Tolerance tol = tolerance(algorithm, static_cast<Relief>(r));
    std::printf("%s%s %-7s worst max %.2e (%s), worst mean %.2e; stated %.2g / %.2g\n",
                algorithm_name(algorithm), gpu ? " (gpu policy)" : "", kReliefNames[r],
                worst[r].max, worst[r].max_case.c_str(), worst[r].mean, tol.max, tol.mean);
  }
}

TEST_P(HardCases, ConstantMapsAreExactlyFlat) {
  // Every algorithm, also where the heights are not round in texel units (1e12 at depth 1e-6:
  // H = 12999999.946752): the bilinear surface of four equal corners is exactly constant.
  Engine engine = this->engine();
  for (float v : {0.0f, 1.0f, -3.5f, 1e12f})
    for (Borders b : {Borders::wrap, Borders::clamp})
      for (double depth : {1e-6, 1.0, 1e3}) {
        HardCase k{"constant", test::flat(13, 7, v), b, depth, Relief::fine};
        BakeSpec spec = spec_for(k, algorithm());
        spec.outputs.push_back(MapKind::horizon);
        spec.horizon.map_azimuths = 2 * spec.horizon.directions;  // the slices' azimuths too
        const BakeOutput out = engine.bake(k.field, spec);
        ASSERT_TRUE(test::maps_are_sound(out.maps));
        const auto& c = test::find_map(out.maps, "shadowed_normal")->pixels;
        const auto& ao = test::find_map(out.maps, "ao")->pixels;
        std::string first;
        int wrong = 0;
        for (std::size_t i = 0; i < ao.size(); ++i)
          if (c[3 * i] != 0.0f || c[3 * i + 1] != 0.0f || c[3 * i + 2] != 1.0f || ao[i] != 1.0f)
            if (wrong++ == 0)
              first = "texel " + std::to_string(i) + ": c = (" + test::short_number(c[3 * i]) +
                      ", " + test::short_number(c[3 * i + 1]) + ", " +
                      test::short_number(c[3 * i + 2]) + "), ao = " + test::short_number(ao[i]);
        const std::string where = "value " + test::short_number(v) + " " +
                                  (b == Borders::wrap ? "wrap" : "clamp") + " depth " +
                                  test::short_number(depth) + ": " + std::to_string(wrong) +
                                  " texels not flat, " + first;
        EXPECT_EQ(wrong, 0) << where;
        // Horizons: flat (0), or none where a clamp border texel looks out of the map (-1).
        int raised = 0;
        float seen = 0.0f;
        for (float s : test::find_map(out.maps, "horizon")->pixels)
          if (s != 0.0f && s != -1.0f && raised++ == 0) seen = s;
        EXPECT_EQ(raised, 0) << where << "; horizon sin " << seen;
      }
}

TEST_P(HardCases, SingleHighestTexelSeesAFlatHorizonInWrap) {
  // METHOD 3: with wrap and unlimited range theta_h >= 0, and nothing rises above the highest
  // texel: its horizon is exactly 0 in every azimuth, and with a symmetric hill (N = z) nothing
  // lies in front of its tangent plane either: c = N and ao = 1 exactly.
  Engine engine = this->engine();
  const int n = 24;
  HardCase k{"single maximum", single_maximum(n), Borders::wrap, 0.2, Relief::fine};
  BakeSpec spec = spec_for(k, algorithm());
  spec.outputs.push_back(MapKind::horizon);
  spec.horizon.map_azimuths = 16;
  const BakeOutput out = engine.bake(k.field, spec);
  const std::size_t top = static_cast<std::size_t>(n / 2) * n + n / 2;
  const auto& horizon = test::find_map(out.maps, "horizon")->pixels;
  for (int j = 0; j < 16; ++j) EXPECT_EQ(horizon[top * 16 + j], 0.0f) << "azimuth " << j;
  const auto& c = test::find_map(out.maps, "shadowed_normal")->pixels;
  EXPECT_EQ(c[3 * top + 2], 1.0f);
  EXPECT_EQ(test::find_map(out.maps, "ao")->pixels[top], 1.0f);
}

// Input hardening at the engine (the hbaked bake path and the service both end here): NaN/Inf
// and heights whose texel units overflow float32 arithmetic are errors naming the texel.
TEST_P(HardCases, NonFiniteAndHugeHeightsAreClearErrors) {
  Engine engine = this->engine();
  HardCase k{"bad", test::flat(6, 4, 0.5f), Borders::wrap, 0.05, Relief::fine};
  const BakeSpec spec = spec_for(k, algorithm());
  auto error_of = [&](const HeightField& f) {
    try {
      engine.bake(f, spec);
    } catch (const Error& e) {
      return std::pair{e.code(), std::string(e.what())};
    }
    return std::pair{ErrorCode::internal, std::string("no error")};
  };
  HeightField f = k.field;
  f.values[2 * 6 + 3] = std::numeric_limits<float>::quiet_NaN();
  auto [code, message] = error_of(f);
  EXPECT_EQ(code, ErrorCode::non_finite);
  EXPECT_NE(message.find("NaN height at texel (3, 2)"), std::string::npos) << message;
  f.values[2 * 6 + 3] = -std::numeric_limits<float>::infinity();
  std::tie(code, message) = error_of(f);
  EXPECT_EQ(code, ErrorCode::non_finite);
  EXPECT_NE(message.find("Inf height at texel (3, 2)"), std::string::npos) << message;
  // Near the float limit: finite in the file, but h * depth * width is not a usable height.
  f.values[2 * 6 + 3] = 3e38f;
  std::tie(code, message) = error_of(f);
  EXPECT_EQ(code, ErrorCode::invalid_image);
  EXPECT_NE(message.find("texel (3, 2)"), std::string::npos) << message;
  EXPECT_NE(message.find("depth"), std::string::npos) << message;
  // Large but within the limit: a sound (very steep) map.
  f.values[2 * 6 + 3] = 1e12f;
  // Sound (|c| <= 1, c.N >= 0, 0 <= ao <= 1) for every algorithm, the fully occluded texel
  // (3, 1) beside the spike included.
  EXPECT_TRUE(test::maps_are_sound(engine.bake(f, spec).maps));
}

INSTANTIATE_TEST_SUITE_P(Algorithms, HardCases,
                         ::testing::Values(HardCaseRun{Algorithm::sweep},
                                           HardCaseRun{Algorithm::march},
                                           HardCaseRun{Algorithm::exact}),
                         run_name);
// The GPU branch of the launch policy on this machine's device (the exact path runs no kernel).
INSTANTIATE_TEST_SUITE_P(GpuLaunchPolicy, HardCases,
                         ::testing::Values(HardCaseRun{Algorithm::sweep, LaunchPolicy::gpu},
                                           HardCaseRun{Algorithm::march, LaunchPolicy::gpu}),
                         run_name);

}  // namespace
}  // namespace hbake
