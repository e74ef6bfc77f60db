// Kernels against the double-precision CPU reference (exact horizons), both borders, several
// direction counts; and the convergence of the integration in D.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "bake/engine.hpp"
#include "bake/engine_testing.hpp"
#include "bake/reference.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

struct ErrorStats {
  double rms_c = 0, max_c = 0, rms_ao = 0, max_ao = 0, max_n = 0;
};

// Engine (march) vs reference on one map: c, ao and normal differences.
ErrorStats compare(Engine& engine, const HeightField& f, Borders borders, double depth, int d,
                   int steps) {
  BakeSpec s;
  s.outputs = {MapKind::normal, MapKind::shadowed_normal, MapKind::ao};
  s.borders = borders;
  s.depth = depth;
  s.quality = Quality::custom;
  s.horizon.algorithm = Algorithm::march;
  s.horizon.directions = d;
  s.horizon.steps = steps;
  const auto out = engine.bake(f, s);
  reference::Options opt;
  opt.borders = borders;
  opt.depth = depth;
  opt.directions = d;
  const auto ref = reference::bake_all(f, opt);
  ErrorStats e;
  const auto& n = out.maps[0].pixels;
  const auto& c = out.maps[1].pixels;
  const auto& ao = out.maps[2].pixels;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    double dc2 = 0;
    for (int a = 0; a < 3; ++a) {
      dc2 += std::pow(c[3 * i + a] - ref[i].shadowed_normal[a], 2);
      e.max_n = std::max(e.max_n, std::abs(n[3 * i + a] - ref[i].normal[a]));
    }
    e.rms_c += dc2;
    e.max_c = std::max(e.max_c, std::sqrt(dc2));
    const double dao = ao[i] - ref[i].ao;
    e.rms_ao += dao * dao;
    e.max_ao = std::max(e.max_ao, std::abs(dao));
  }
  e.rms_c = std::sqrt(e.rms_c / ref.size());
  e.rms_ao = std::sqrt(e.rms_ao / ref.size());
  return e;
}

struct Case {
  const char* name;
  HeightField field;
  double depth;
};

std::vector<Case> cases() {
  return {{"bumps", test::bumps(32, 24), 0.1},
          {"noise", test::noise(24, 20, 99), 0.02},
          {"step", test::step(32, 16), 0.05}};
}

// With 1024 steps (<= 1/16 texel over the whole range here) the march finds the exact horizon
// up to what falls between samples. That error is first order in the step: measured on these
// maps, 4x more steps gave 3.5-4x smaller errors (256 -> 1024 -> 4096 steps, noise/wrap rms
// |dc| 2.6e-3 -> 6.7e-4 -> 1.7e-4), so the march converges to the reference.
TEST(DeviceReference, FineMarchMatchesExactHorizons) {
  Engine engine;
  for (const auto& c : cases())
    for (Borders b : {Borders::wrap, Borders::clamp})
      for (int d : {8, 16}) {
        const ErrorStats e = compare(engine, c.field, b, c.depth, d, 1024);
        SCOPED_TRACE(std::string(c.name) + (b == Borders::wrap ? " wrap" : " clamp") +
                     " D=" + std::to_string(d));
        EXPECT_LT(e.max_n, 1e-5);
        EXPECT_LT(e.rms_c, 1e-3);
        EXPECT_LT(e.max_c, 5e-3);
        EXPECT_LT(e.rms_ao, 1.5e-3);
        EXPECT_LT(e.max_ao, 6e-3);
        std::printf("%-6s %-5s D=%-3d  rms|dc| %.2e  max %.2e  rms|dao| %.2e  max %.2e\n", c.name,
                    b == Borders::wrap ? "wrap" : "clamp", d, e.rms_c, e.max_c, e.rms_ao, e.max_ao);
      }
}

// The production step budget (64 geometric steps) trades accuracy for time; its error bound
// here is the looser one documented in docs/BENCHMARKS.md.
TEST(DeviceReference, ProductionMarchIsCloseToExactHorizons) {
  Engine engine;
  for (const auto& c : cases())
    for (Borders b : {Borders::wrap, Borders::clamp}) {
      const ErrorStats e = compare(engine, c.field, b, c.depth, 16, 64);
      SCOPED_TRACE(std::string(c.name) + (b == Borders::wrap ? " wrap" : " clamp"));
      // White noise at 64 steps is the worst case here (measured rms |dc| 7.7e-3, |dao| 1.3e-2).
      EXPECT_LT(e.rms_c, 1e-2);
      EXPECT_LT(e.max_c, 6e-2);
      EXPECT_LT(e.rms_ao, 2e-2);
      EXPECT_LT(e.max_ao, 8e-2);
      std::printf("%-6s %-5s steps=64  rms|dc| %.2e  max %.2e  rms|dao| %.2e  max %.2e\n", c.name,
                  b == Borders::wrap ? "wrap" : "clamp", e.rms_c, e.max_c, e.rms_ao, e.max_ao);
    }
}

// Quadrature in D: real horizons are continuous in azimuth with kinks where the occluder
// changes, and the midpoint rule on a kinked integrand converges as 1/D^2, ~4x per doubling
// (METHOD 4). The horizon here has two kinks (|sin|) and stays above the tangent plane. (Where
// the horizon is smooth and only crosses the tangent plane, the integrand is C1 there and the
// error falls ~8x per doubling: measured 13x, 8x, 8x for D = 8..64.) A kink's error oscillates
// with its position on the azimuth grid, so the error is the RMS over 64 texels whose horizon
// functions are rotated copies. Checked on the kernel's float32 integration against the double
// reference at D = 8192.
TEST(DeviceReference, IntegrationErrorFallsFourfoldPerDoubling) {
  Engine engine;
  const int texels = 64;
  const double gx = 0.2, gy = -0.1, inv = 1.0 / std::sqrt(gx * gx + gy * gy + 1.0);
  const reference::Vec3 n{-gx * inv, -gy * inv, inv};
  auto slope_at = [](double phi, double shift) {
    return 0.35 + 0.4 * std::abs(std::sin(phi - shift)) + 0.1 * std::cos(phi);
  };
  // Golden-angle shifts: kink positions spread evenly over the azimuth grid of every D.
  auto shift_of = [](int i) { return 2.399963229728653 * i + 0.1; };
  auto slopes_for = [&](int d, double shift) {
    std::vector<double> s(d);
    for (int k = 0; k < d; ++k) s[k] = slope_at(2 * std::numbers::pi * (k + 0.5) / d, shift);
    return s;
  };
  std::vector<reference::TexelMaps> truth;
  for (int i = 0; i < texels; ++i)
    truth.push_back(reference::integrate_slices(n, slopes_for(8192, shift_of(i))));
  std::vector<double> errors;
  const std::vector<int> ds = {8, 16, 32, 64};
  for (int d : ds) {
    std::vector<float> normals, slopes(static_cast<std::size_t>(texels) * d);
    for (int i = 0; i < texels; ++i) {
      for (double x : n) normals.push_back(static_cast<float>(x));
      const auto s = slopes_for(d, shift_of(i));
      for (int k = 0; k < d; ++k) slopes[static_cast<std::size_t>(k) * texels + i] = s[k];
    }
    BakeSpec spec;
    spec.outputs = {MapKind::shadowed_normal, MapKind::ao};
    const auto maps = testing::integrate_horizons(engine, texels, 1, normals, slopes, d, spec);
    double e2 = 0;
    for (int i = 0; i < texels; ++i) {
      for (int a = 0; a < 3; ++a)
        e2 += std::pow(maps[0].pixels[3 * i + a] - truth[i].shadowed_normal[a], 2);
      e2 += std::pow(maps[1].pixels[i] - truth[i].ao, 2);
    }
    errors.push_back(std::sqrt(e2 / texels));
  }
  for (std::size_t i = 0; i < ds.size(); ++i) std::printf("D=%d error %.3e\n", ds[i], errors[i]);
  for (std::size_t i = 1; i < ds.size(); ++i) {
    const double ratio = errors[i - 1] / errors[i];
    EXPECT_GT(ratio, 2.8) << "D " << ds[i - 1] << " -> " << ds[i];
    EXPECT_LT(ratio, 5.7) << "D " << ds[i - 1] << " -> " << ds[i];
  }
}

}  // namespace
}  // namespace hbake
