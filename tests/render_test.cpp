// Lit renders (server/bake/render): with no occluders every method but rnm is max(0, L.N)
// exactly; the ground truth agrees with a Monte-Carlo shadow ray; the uniform-sky closed forms
// agree with a direct quadrature of each method's shading.
#include "bake/render.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "bake/monte_carlo.hpp"
#include "bake/preview.hpp"
#include "test_maps.hpp"

namespace hbake::render {
namespace {

constexpr double pi = std::numbers::pi;

MapImage image(const char* name, int w, int h, int channels) {
  MapImage m;
  m.name = name;
  m.width = w;
  m.height = h;
  m.channel_names.assign(static_cast<std::size_t>(channels), "Y");
  m.pixels.assign(static_cast<std::size_t>(w) * h * channels, 0.0f);
  return m;
}

std::vector<Vec3> lights() {
  std::vector<Vec3> out;
  for (double e : {5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 80.0, 90.0})
    for (int a = 0; a < 16; ++a) out.push_back(light_direction(e * pi / 180, 2 * pi * a / 16));
  return out;
}

TEST(Render, UnoccludedMethodsAreLambertExactly) {
  // A tilted plane with clamp borders: nothing occludes, so an unoccluded texel stores c = N,
  // B = N, ao = 1 (the engine's exact cases), and every method but rnm shades max(0, L.N).
  const HeightField f = test::plane(12, 9, 0.1f, 0.01f, -0.02f);
  reference::Options opt;
  opt.borders = Borders::clamp;
  opt.depth = 0.5;
  const reference::PreparedMap map(f, opt);
  MapImage n = image("normal", f.width, f.height, 3), ao = image("ao", f.width, f.height, 1);
  for (int row = 0; row < f.height; ++row)
    for (int col = 0; col < f.width; ++col) {
      const std::size_t i = static_cast<std::size_t>(row) * f.width + col;
      const Vec3 v = reference::normal_at(map, col, row);
      for (int a = 0; a < 3; ++a) n.pixels[3 * i + a] = static_cast<float>(v[a]);
      ao.pixels[i] = 1.0f;
    }
  const MethodMaps maps{&n, &n, &ao, &n, nullptr};
  for (const Vec3& l : lights()) {
    const auto classic = shade(Method::classic_normal, maps, l);
    EXPECT_EQ(shade(Method::shadowed_normal, maps, l), classic);
    EXPECT_EQ(shade(Method::bent_normal, maps, l), classic);
    const auto truth = ground_truth(map, l);
    for (int row = 0; row < f.height; ++row)
      for (int col = 0; col < f.width; ++col) {
        const std::size_t i = static_cast<std::size_t>(row) * f.width + col;
        const Vec3 v = reference::normal_at(map, col, row);
        const double lambert = std::max(0.0, l[0] * v[0] + l[1] * v[1] + l[2] * v[2]);
        if (lambert < 1e-9) continue;  // grazing the plane: the horizon test is a tie
        ASSERT_EQ(truth[i], static_cast<float>(lambert)) << col << "," << row;
        ASSERT_EQ(classic[i], static_cast<float>(std::max(0.0, l[0] * n.pixels[3 * i] +
                                                                   l[1] * n.pixels[3 * i + 1] +
                                                                   l[2] * n.pixels[3 * i + 2])));
      }
  }
}

TEST(Render, FlatRnmIsOneFromTheZenith) {
  MapImage w = image("rnm", 3, 2, 3);
  for (float& x : w.pixels) x = static_cast<float>(1.0 / std::sqrt(3.0));
  const MethodMaps maps{nullptr, nullptr, nullptr, nullptr, &w};
  for (float v : shade(Method::rnm, maps, {0, 0, 1})) EXPECT_NEAR(v, 1.0, 1e-7);
  // Unshadowed flat rnm is not Lambert off the zenith (the basis' known lobe error) ...
  const auto low = shade(Method::rnm, maps, light_direction(20 * pi / 180, 0.3));
  EXPECT_GT(std::abs(low[0] - std::sin(20 * pi / 180)), 1e-2);
  // ... and integrates to the unoccluded sky exactly like N: (1 + 1/sqrt 3)/2 * 3/sqrt 3 = 1.37.
  EXPECT_NEAR(uniform_sky(Method::rnm, maps)[0], (1 + 1 / std::sqrt(3.0)) / 2 * std::sqrt(3.0),
              1e-6);
}

TEST(Render, GroundTruthMatchesMonteCarloShadowRays) {
  const HeightField f = test::noise(16, 16, 7);
  reference::Options opt;
  opt.borders = Borders::wrap;
  opt.depth = 0.05;
  const reference::PreparedMap map(f, opt);
  int compared = 0, shadowed = 0;
  for (int row = 0; row < f.height; row += 3)
    for (int col = 0; col < f.width; col += 3)
      for (const Vec3& l : lights()) {
        const Vec3 n = reference::normal_at(map, col, row);
        const double lambert = std::max(0.0, l[0] * n[0] + l[1] * n[1] + l[2] * n[2]);
        if (lambert <= 0.0) continue;
        const double slope = reference::horizon_slope(map, col, row, std::atan2(l[1], l[0]));
        if (std::abs(l[2] - slope * std::hypot(l[0], l[1])) < 1e-9) continue;  // a tie
        const bool blocked = monte_carlo::ray_blocked(f, opt, col, row, l);
        ASSERT_EQ(ground_truth_texel(map, col, row, l), blocked ? 0.0 : lambert)
            << col << "," << row << " L " << l[0] << " " << l[1] << " " << l[2];
        ++compared;
        shadowed += blocked;
      }
  EXPECT_GT(compared, 1000);
  EXPECT_GT(shadowed, 50);  // the test sees shadows, not only lit texels
}

TEST(Render, UniformSkyClosedFormsMatchQuadrature) {
  MapImage n = image("normal", 1, 1, 3), c = image("c", 1, 1, 3), b = image("b", 1, 1, 3),
           ao = image("ao", 1, 1, 1), w = image("rnm", 1, 1, 3);
  n.pixels = {0.3f, -0.2f, 0.9327379f};
  c.pixels = {0.2f, -0.1f, 0.7f};
  b.pixels = {0.1f, 0.25f, 0.9630680f};
  ao.pixels = {0.7f};
  w.pixels = {0.4f, 0.55f, 0.3f};
  const MethodMaps maps{&n, &c, &ao, &b, &w};
  for (Method m :
       {Method::classic_normal, Method::shadowed_normal, Method::bent_normal, Method::rnm}) {
    // (1/pi) int_{z>0} shade dL by the midpoint rule in (elevation, azimuth).
    const int ne = 200, na = 400;
    double sum = 0.0;
    for (int i = 0; i < ne; ++i) {
      const double e = (i + 0.5) * (pi / 2) / ne;
      for (int j = 0; j < na; ++j)
        sum += shade(m, maps, light_direction(e, (j + 0.5) * 2 * pi / na))[0] * std::cos(e);
    }
    sum *= (pi / 2 / ne) * (2 * pi / na) / pi;
    EXPECT_NEAR(uniform_sky(m, maps)[0], sum, 2e-4) << method_name(m);
  }
}

TEST(Preview, MapsSideBySideThenTheLitShadowedNormal) {
  MapImage n = image("normal", 8, 6, 3), c = image("shadowed_normal", 8, 6, 3),
           ao = image("ao", 8, 6, 1);
  for (std::size_t i = 0; i < 48; ++i) {
    n.pixels[3 * i + 2] = 1.0f;
    c.pixels[3 * i] = 0.1f * static_cast<float>(i % 5);
    c.pixels[3 * i + 2] = 0.5f + 0.01f * static_cast<float>(i);
    ao.pixels[i] = 0.25f;
  }
  BakeSpec spec;
  const MapImage p = make_preview({n, c, ao}, spec);
  ASSERT_EQ(p.width, 4 * 8 + 3 * 2);  // normal, shadowed_normal, ao, lit; 2-texel gaps
  ASSERT_EQ(p.height, 6);
  EXPECT_FLOAT_EQ(p.pixels[2], 1.0f);                  // normal z=1 -> 1
  EXPECT_FLOAT_EQ(p.pixels[(2 * 10 + 0) * 3], 0.25f);  // ao tile starts at x = 20
  const MethodMaps maps{&c, &c, nullptr, nullptr, nullptr};
  const auto lit =
      shade(Method::shadowed_normal, maps,
            light_direction(kPreviewElevationDeg * pi / 180, kPreviewAzimuthDeg * pi / 180));
  for (int r = 0; r < 6; ++r)
    for (int col = 0; col < 8; ++col)
      ASSERT_FLOAT_EQ(p.pixels[(static_cast<std::size_t>(r) * p.width + 30 + col) * 3],
                      std::clamp(lit[static_cast<std::size_t>(r) * 8 + col], 0.0f, 1.0f));
  // Large maps are sampled down to kPreviewTile on the longer side.
  const MapImage big = make_preview({image("ao", 600, 300, 1)}, spec);
  EXPECT_EQ(big.width, kPreviewTile);
  EXPECT_EQ(big.height, kPreviewTile / 2);
}

}  // namespace
}  // namespace hbake::render
