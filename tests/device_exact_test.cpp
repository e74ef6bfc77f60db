// METHOD 4's exact cases on the device, float32 to 1e-6: flat maps, tilted planes with clamp
// borders, a round pit of uniform horizon; and the kernel's integration against the double
// reference for arbitrary normals and horizons, including the numerically hard ones.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "bake/engine.hpp"
#include "bake/engine_testing.hpp"
#include "bake/reference.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

const MapImage& map_of(const std::vector<MapImage>& maps, const std::string& name) {
  for (const auto& m : maps)
    if (m.name == name) return m;
  throw std::runtime_error("map " + name + " missing");
}

BakeSpec all_maps_spec(int directions, Borders borders) {
  BakeSpec s;
  s.outputs = {MapKind::normal, MapKind::shadowed_normal, MapKind::ao, MapKind::bent_normal};
  s.borders = borders;
  s.quality = Quality::custom;
  s.horizon.algorithm = Algorithm::march;
  s.horizon.directions = directions;
  s.horizon.steps = 48;
  s.depth = 0.3;
  return s;
}

TEST(DeviceExact, FlatMapIsExactForAnyDirectionCount) {
  Engine engine;
  for (Borders b : {Borders::wrap, Borders::clamp})
    for (int d : {4, 7, 32}) {
      const auto out = engine.bake(test::flat(37, 21, 0.25f), all_maps_spec(d, b));
      const auto& c = map_of(out.maps, "shadowed_normal");
      const auto& ao = map_of(out.maps, "ao");
      const auto& bent = map_of(out.maps, "bent_normal");
      for (std::size_t i = 0; i < ao.pixels.size(); ++i) {
        // Exact, not 0.9999: nothing is occluded, so nothing is subtracted.
        ASSERT_EQ(c.pixels[3 * i], 0.0f);
        ASSERT_EQ(c.pixels[3 * i + 1], 0.0f);
        ASSERT_EQ(c.pixels[3 * i + 2], 1.0f);
        ASSERT_EQ(ao.pixels[i], 1.0f);
        ASSERT_EQ(bent.pixels[3 * i + 2], 1.0f);
      }
    }
}

TEST(DeviceExact, TiltedPlaneWithClampGivesTheNormal) {
  Engine engine;
  // Slope per texel in H units: 0.004 * depth * width = 0.004 * 0.3 * 40 = 0.048 and 0.084.
  const HeightField f = test::plane(40, 24, 0.1f, 0.004f, 0.007f);
  for (int d : {8, 32}) {
    const auto out = engine.bake(f, all_maps_spec(d, Borders::clamp));
    const auto& n = map_of(out.maps, "normal");
    const auto& c = map_of(out.maps, "shadowed_normal");
    const auto& ao = map_of(out.maps, "ao");
    const double gx = 0.004 * 0.3 * 40, gy = -0.007 * 0.3 * 40;  // dH/dx, dH/dy (+y up)
    const double inv = 1.0 / std::sqrt(gx * gx + gy * gy + 1.0);
    for (std::size_t i = 0; i < ao.pixels.size(); ++i) {
      ASSERT_NEAR(n.pixels[3 * i], -gx * inv, 1e-6);
      ASSERT_NEAR(n.pixels[3 * i + 1], -gy * inv, 1e-6);
      ASSERT_NEAR(n.pixels[3 * i + 2], inv, 1e-6);
      for (int a = 0; a < 3; ++a) ASSERT_NEAR(c.pixels[3 * i + a], n.pixels[3 * i + a], 1e-6);
      ASSERT_NEAR(ao.pixels[i], 1.0, 1e-6);
    }
  }
}

TEST(DeviceExact, RoundPitOfUniformHorizon) {
  Engine engine;
  const int w = 5, h = 3;
  const std::vector<float> normals = [&] {
    std::vector<float> v;
    for (int i = 0; i < w * h; ++i) v.insert(v.end(), {0.0f, 0.0f, 1.0f});
    return v;
  }();
  for (double deg : {30.0, 5.0, 60.0, 85.0})
    for (int d : {4, 16, 64}) {
      const double th = deg * std::numbers::pi / 180.0;
      const std::vector<float> slopes(static_cast<std::size_t>(w) * h * d,
                                      static_cast<float>(std::tan(th)));
      const auto maps = testing::integrate_horizons(engine, w, h, normals, slopes, d,
                                                    all_maps_spec(d, Borders::wrap));
      const auto& c = map_of(maps, "shadowed_normal");
      const auto& ao = map_of(maps, "ao");
      const double s = std::sin(th);
      for (int i = 0; i < w * h; ++i) {
        ASSERT_NEAR(c.pixels[3 * i], 0.0, 1e-6);
        ASSERT_NEAR(c.pixels[3 * i + 1], 0.0, 1e-6);
        ASSERT_NEAR(c.pixels[3 * i + 2], 1.0 - s * s * s, 1e-6) << deg << " deg, D=" << d;
        ASSERT_NEAR(ao.pixels[i], std::cos(th) * std::cos(th), 1e-6) << deg << " deg, D=" << d;
      }
    }
  // The numbers METHOD 4 quotes for 30 degrees.
  const std::vector<float> slopes(static_cast<std::size_t>(w) * h * 8,
                                  static_cast<float>(std::tan(std::numbers::pi / 6)));
  const auto maps = testing::integrate_horizons(engine, w, h, normals, slopes, 8,
                                                all_maps_spec(8, Borders::wrap));
  EXPECT_NEAR(map_of(maps, "shadowed_normal").pixels[2], 0.875, 1e-6);
  EXPECT_NEAR(map_of(maps, "ao").pixels[0], 0.75, 1e-6);
}

// Float32 integration vs the double reference for random tilted normals and random horizons,
// with the hard cases mixed in: horizons a hair above the tangent plane, near +-90 degrees,
// below the tangent plane (no occlusion), and no sample at all (-inf).
TEST(DeviceExact, IntegrationMatchesDoubleReferenceOnHardHorizons) {
  Engine engine;
  const int w = 16, h = 4, d = 24;
  std::mt19937 rng(1234);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<float> normals;
  std::vector<reference::Vec3> ref_normals;
  for (int i = 0; i < w * h; ++i) {
    const double gx = 2.5 * u(rng), gy = 2.5 * u(rng);
    const double inv = 1.0 / std::sqrt(gx * gx + gy * gy + 1.0);
    const reference::Vec3 n{-gx * inv, -gy * inv, inv};
    ref_normals.push_back(n);
    for (double x : n) normals.push_back(static_cast<float>(x));
  }
  std::vector<float> slopes(static_cast<std::size_t>(w) * h * d);
  std::vector<std::vector<double>> ref_slopes(w * h, std::vector<double>(d));
  for (int k = 0; k < d; ++k) {
    const double phi = 2 * std::numbers::pi * (k + 0.5) / d;
    for (int i = 0; i < w * h; ++i) {
      const auto& n = ref_normals[i];
      const double a = n[0] * std::cos(phi) + n[1] * std::sin(phi);
      const double tan_n = -a / n[2];  // the tangent plane's slope in this azimuth
      double s;
      switch ((i + k) % 6) {
        case 0:
          s = tan_n + 1e-4 * std::abs(u(rng));
          break;  // grazing above
        case 1:
          s = 50.0 + 1e3 * std::abs(u(rng));
          break;  // near +90 degrees
        case 2:
          s = tan_n - 0.5 * std::abs(u(rng));
          break;  // below: unoccluded
        case 3:
          s = -std::numeric_limits<double>::infinity();
          break;  // no sample
        default:
          s = 3.0 * u(rng);
          break;
      }
      const float sf = static_cast<float>(s);
      slopes[static_cast<std::size_t>(k) * w * h + i] = sf;
      ref_slopes[i][k] = static_cast<double>(sf);  // the same input the kernel sees
    }
  }
  BakeSpec spec = all_maps_spec(d, Borders::wrap);
  spec.outputs.push_back(MapKind::rnm);
  const auto maps = testing::integrate_horizons(engine, w, h, normals, slopes, d, spec);
  spec.bent_weighting = BentWeighting::uniform;
  spec.rnm_shadowed = false;
  const auto maps_u = testing::integrate_horizons(engine, w, h, normals, slopes, d, spec);
  const auto& c = map_of(maps, "shadowed_normal");
  const auto& ao = map_of(maps, "ao");
  const auto& rnm = map_of(maps, "rnm");
  const auto& rnm_classic = map_of(maps_u, "rnm");
  const auto& bu = map_of(maps_u, "bent_normal");
  for (int i = 0; i < w * h; ++i) {
    const auto ref = reference::integrate_slices(ref_normals[i], ref_slopes[i]);
    for (int a = 0; a < 3; ++a) {
      // Float32 with factored differences: a few ulp of the unit-length inputs.
      EXPECT_NEAR(c.pixels[3 * i + a], ref.shadowed_normal[a], 2e-6) << "texel " << i;
      EXPECT_NEAR(bu.pixels[3 * i + a], ref.bent_uniform[a], 4e-6) << "texel " << i;
      EXPECT_NEAR(rnm.pixels[3 * i + a], ref.rnm[a], 2e-6) << "texel " << i;
      EXPECT_NEAR(rnm_classic.pixels[3 * i + a], ref.rnm_classic[a], 1e-6) << "texel " << i;
    }
    EXPECT_NEAR(ao.pixels[i], ref.ao, 2e-6) << "texel " << i;
  }
}

// rnm (METHOD 5): a flat unshadowed texel has w_i = 1/sqrt 3 exactly, for any D and both
// borders and algorithms, and lit from the zenith its shading sums to 1.
TEST(DeviceExact, RnmFlatUnshadowedIsExact) {
  Engine engine;
  const float third = static_cast<float>(1.0 / std::sqrt(3.0));
  for (Algorithm alg : {Algorithm::march, Algorithm::sweep})
    for (Borders b : {Borders::wrap, Borders::clamp})
      for (bool shadowed : {true, false})
        for (int d : {7}) {  // any D: the reference tests vary it
          BakeSpec s = all_maps_spec(d, b);
          s.outputs = {MapKind::rnm};
          s.horizon.algorithm = alg;
          s.rnm_shadowed = shadowed;
          const auto out = engine.bake(test::flat(19, 11, 0.5f), s);
          const auto& w = map_of(out.maps, "rnm");
          for (std::size_t i = 0; i < w.pixels.size() / 3; ++i) {
            double zenith = 0.0;
            for (int a = 0; a < 3; ++a) {
              ASSERT_EQ(w.pixels[3 * i + a], third);
              zenith += w.pixels[3 * i + a] / std::sqrt(3.0);  // max(0, z . b_i) = 1/sqrt 3
            }
            ASSERT_NEAR(zenith, 1.0, 1e-6);
          }
        }
}

// The classic option is max(0, N.b_i) of the normal map, to float rounding; "-Y" swaps w1, w2.
TEST(DeviceExact, ClassicRnmIsTheClampedProjectionOfTheNormal) {
  Engine engine;
  const HeightField f = test::bumps(24, 16);
  for (bool y_down : {false, true}) {
    BakeSpec s = all_maps_spec(8, Borders::wrap);
    s.outputs = {MapKind::normal, MapKind::rnm};
    s.rnm_shadowed = false;
    s.format.normal_y_down = y_down;
    const auto out = engine.bake(f, s);
    const auto& n = map_of(out.maps, "normal");
    const auto& w = map_of(out.maps, "rnm");
    for (std::size_t i = 0; i < w.pixels.size() / 3; ++i) {
      // Back to the +Y frame, then project onto Valve's basis.
      const reference::Vec3 nv{n.pixels[3 * i], (y_down ? -1.0 : 1.0) * n.pixels[3 * i + 1],
                               n.pixels[3 * i + 2]};
      const reference::Vec3 expect = reference::rnm_classic(nv);
      ASSERT_NEAR(w.pixels[3 * i], expect[0], 2e-7);
      ASSERT_NEAR(w.pixels[3 * i + 1], expect[y_down ? 2 : 1], 2e-7);
      ASSERT_NEAR(w.pixels[3 * i + 2], expect[y_down ? 1 : 2], 2e-7);
    }
  }
}

// A full bake with shadowed rnm against the CPU reference on the same exact horizons
// (algorithm exact) and with the device sweep: the same visible set gives the same weights.
TEST(DeviceExact, ShadowedRnmBakeAgreesWithTheReference) {
  Engine engine;
  const HeightField f = test::bumps(24, 16);
  BakeSpec s = all_maps_spec(16, Borders::wrap);
  s.outputs = {MapKind::shadowed_normal, MapKind::rnm};
  s.horizon.algorithm = Algorithm::sweep;
  const auto dev = engine.bake(f, s);
  s.horizon.algorithm = Algorithm::exact;
  const auto ref = engine.bake(f, s);
  auto worst = [&](const char* name) {
    const auto& a = map_of(dev.maps, name);
    const auto& b = map_of(ref.maps, name);
    double e = 0.0;
    for (std::size_t i = 0; i < a.pixels.size(); ++i)
      e = std::max(e, std::abs(static_cast<double>(a.pixels[i]) - b.pixels[i]));
    return e;
  };
  const auto& r = map_of(ref.maps, "rnm");
  double below = 0.0;
  for (float w : r.pixels) below = std::max(below, 1.0 / std::sqrt(3.0) - w);
  // The sweep's horizons between lines differ from exact ones; rnm sees them like c does.
  EXPECT_LT(worst("rnm"), 2.0 * worst("shadowed_normal"));
  EXPECT_GT(below, 1e-2);  // the map is actually shadowed somewhere
}

}  // namespace
}  // namespace hbake
