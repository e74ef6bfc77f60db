// The hard-case catalog (METHOD 8, docs/numerics.md): generated height maps that break naive
// bakers. For each: no NaN/Inf in any output, |c| <= 1, c.N >= 0, 0 <= ao <= 1 (map_checks.hpp),
// and agreement with the CPU reference (exact horizons, double) within the case's stated
// tolerance. The device march uses sub-texel uniform steps here (range / steps <= 0.5 texel),
// so the tolerance measures the march's sampling of the bilinear surface, not a coarse preset.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <string>
#include <tuple>
#include <vector>

#include "bake/engine.hpp"
#include "bake/reference.hpp"
#include "common/error.hpp"
#include "map_checks.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

constexpr int kDirections = 32;

// Stated tolerances, |device - reference| on every component of c and on ao (max over texels,
// mean over texels). The march samples the bilinear surface at points, so its horizons are
// below the exact suprema by a first-order error that grows with the relief per texel:
// fine: gentle relief; steep: cliffs, spikes, ridges, checkerboards up to depth 1 (single
// texels near an edge differ by up to ~0.15 where a sample misses a vertex); extreme: depth 1e3
// (horizons within a degree of the zenith: a missed peak changes one texel's ao a lot).
struct Tolerance {
  double max, mean;
};
constexpr Tolerance kFine{5e-3, 1e-3}, kSteep{0.15, 0.04}, kExtreme{0.6, 0.06};

struct HardCase {
  std::string name;
  HeightField field;
  Borders borders;
  double depth;
  Tolerance tol;
};

BakeSpec spec_for(const HardCase& k) {
  BakeSpec s;
  s.outputs = {MapKind::normal, MapKind::shadowed_normal, MapKind::ao, MapKind::bent_normal};
  s.borders = k.borders;
  s.depth = k.depth;
  s.quality = Quality::custom;
  s.horizon.algorithm = Algorithm::march;
  s.horizon.directions = kDirections;
  // Uniform steps of <= 0.5 texel over the whole range (wrap: two tile lengths).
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
    const Tolerance tol = depth < 0.1 ? kFine : depth <= 1.0 ? kSteep : kExtreme;
    k.push_back({"cliff depth " + std::to_string(depth), cliff(24), Borders::wrap, depth, tol});
    k.push_back(
        {"cliff clamp depth " + std::to_string(depth), cliff(24), Borders::clamp, depth, tol});
  }
  for (double depth : {0.05, 1.0}) {
    k.push_back({"spike", spike(24), Borders::wrap, depth, kSteep});
    k.push_back({"ridge", ridge(24, false, false), Borders::wrap, depth, kSteep});
    k.push_back({"trench", ridge(24, false, true), Borders::wrap, depth, kSteep});
    k.push_back({"diagonal ridge", ridge(24, true, false), Borders::wrap, depth, kSteep});
    k.push_back({"diagonal trench", ridge(24, true, true), Borders::clamp, depth, kSteep});
  }
  k.push_back({"8-bit terraces", terraces(32), Borders::clamp, 0.3, kSteep});
  k.push_back({"single maximum", single_maximum(24), Borders::wrap, 0.2, kFine});
  k.push_back({"checkerboard", checkerboard(16, 16), Borders::wrap, 0.05, kSteep});
  k.push_back({"checkerboard odd", checkerboard(15, 9), Borders::clamp, 0.5, kSteep});
  for (double depth : {1e-6, 1e-3, 1.0, 1e3})
    k.push_back({"noise depth " + std::to_string(depth), test::noise(20, 20, 5), Borders::wrap,
                 depth,
                 depth < 0.1    ? kFine
                 : depth <= 1.0 ? kSteep
                                : kExtreme});
  for (auto [w, h] : {std::pair{1, 1}, {1, 9}, {9, 1}, {3, 5}, {37, 23}})
    for (Borders b : {Borders::wrap, Borders::clamp})
      k.push_back({"size " + std::to_string(w) + "x" + std::to_string(h), test::noise(w, h, 9), b,
                   0.2, kSteep});
  // Grazing horizons: deep narrow wells, every horizon within a few degrees of the zenith.
  k.push_back({"grazing", test::noise(16, 16, 2), Borders::wrap, 1e3, kExtreme});
  return k;
}

TEST(HardCases, EveryCaseIsSoundAndAgreesWithTheReference) {
  Engine engine;
  for (const HardCase& k : catalog()) {
    SCOPED_TRACE(k.name);
    const BakeSpec spec = spec_for(k);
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
    EXPECT_LE(en.max, 1e-5);  // normals: float rounding only
    EXPECT_LE(ec.max, k.tol.max);
    EXPECT_LE(ec.mean, k.tol.mean);
    EXPECT_LE(ea.max, k.tol.max);
    EXPECT_LE(ea.mean, k.tol.mean);
  }
}

TEST(HardCases, ConstantMapsAreExactlyFlat) {
  Engine engine;
  for (float v : {0.0f, 1.0f, -3.5f, 1e12f})
    for (Borders b : {Borders::wrap, Borders::clamp})
      for (double depth : {1e-6, 1.0, 1e3}) {
        HardCase k{"constant", test::flat(13, 7, v), b, depth, kFine};
        BakeSpec spec = spec_for(k);
        spec.outputs.push_back(MapKind::horizon);
        const BakeOutput out = engine.bake(k.field, spec);
        ASSERT_TRUE(test::maps_are_sound(out.maps));
        const auto& c = test::find_map(out.maps, "shadowed_normal")->pixels;
        const auto& ao = test::find_map(out.maps, "ao")->pixels;
        for (std::size_t i = 0; i < ao.size(); ++i) {
          ASSERT_EQ(c[3 * i], 0.0f);
          ASSERT_EQ(c[3 * i + 1], 0.0f);
          ASSERT_EQ(c[3 * i + 2], 1.0f);
          ASSERT_EQ(ao[i], 1.0f);
        }
      }
}

TEST(HardCases, SingleHighestTexelSeesAFlatHorizonInWrap) {
  // METHOD 3: with wrap and unlimited range theta_h >= 0, and nothing rises above the highest
  // texel: its horizon is exactly 0 in every azimuth, and with a symmetric hill (N = z) nothing
  // lies in front of its tangent plane either: c = N and ao = 1 exactly.
  Engine engine;
  const int n = 24;
  HardCase k{"single maximum", single_maximum(n), Borders::wrap, 0.2, kFine};
  BakeSpec spec = spec_for(k);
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
TEST(HardCases, NonFiniteAndHugeHeightsAreClearErrors) {
  Engine engine;
  HardCase k{"bad", test::flat(6, 4, 0.5f), Borders::wrap, 0.05, kFine};
  const BakeSpec spec = spec_for(k);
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
  EXPECT_TRUE(test::maps_are_sound(engine.bake(f, spec).maps));
}

}  // namespace
}  // namespace hbake
