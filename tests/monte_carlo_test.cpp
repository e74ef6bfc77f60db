// The Monte-Carlo ray caster (METHOD 6): its ray test against hand-worked geometry, its estimator
// against known integrals, and then the horizon reference against it on small maps.
#include "bake/monte_carlo.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "bake/reference.hpp"

namespace hbake::monte_carlo {
namespace {

using reference::Options;
using reference::Vec3;

constexpr double pi = std::numbers::pi;

HeightField make_field(int width, int height, const std::function<double(int, int)>& h) {
  HeightField field;
  field.width = width;
  field.height = height;
  field.values.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      field.values[static_cast<std::size_t>(row * width + col)] = static_cast<float>(h(col, row));
    }
  }
  return field;
}

Vec3 normalized(const Vec3& v) {
  const double length = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return {v[0] / length, v[1] / length, v[2] / length};
}

// A ray toward azimuth phi that rises `rise` texels per texel of horizontal distance.
Vec3 ray(double phi, double rise) {
  return normalized({std::cos(phi), std::sin(phi), rise});
}

// --- ray_blocked: exact geometry ----------------------------------------------------------------

TEST(MonteCarloRay, FlatMapBlocksOnlyDownwardRays) {
  const HeightField field = make_field(8, 6, [](int, int) { return 0.4; });
  for (Borders borders : {Borders::wrap, Borders::clamp}) {
    Options options;
    options.borders = borders;
    EXPECT_FALSE(ray_blocked(field, options, 3, 2, {0, 0, 1}));
    EXPECT_FALSE(ray_blocked(field, options, 3, 2, normalized({1e-3, -2e-3, 1})));
    EXPECT_FALSE(ray_blocked(field, options, 0, 0, normalized({-1, 0.5, 0.01})));
    for (int k = 0; k < 16; ++k) {
      EXPECT_FALSE(ray_blocked(field, options, 5, 4, ray(2 * pi * k / 16, 0.05)));
      EXPECT_TRUE(ray_blocked(field, options, 5, 4, ray(2 * pi * k / 16, -0.05)));
    }
    EXPECT_TRUE(ray_blocked(field, options, 3, 2, {0, 0, -1}));
  }
}

TEST(MonteCarloRay, WallBlocksExactlyBelowItsTopEdge) {
  // Columns >= 8 at H = 1 * 0.08 * 16 = 1.28, ramp from col 7 to 8. From col 5 toward azimuth
  // phi the top edge (col 8) is 3 / cos(phi) away: blocked iff rise < 1.28 cos(phi) / 3.
  const HeightField field = make_field(16, 12, [](int col, int) { return col >= 8 ? 1.0 : 0.0; });
  const double top = 1.28;
  for (Borders borders : {Borders::wrap, Borders::clamp}) {
    Options options;
    options.borders = borders;
    options.depth = 0.08;
    for (double phi : {0.0, 0.2, -0.45}) {
      const double threshold = top * std::cos(phi) / 3;
      EXPECT_TRUE(ray_blocked(field, options, 5, 6, ray(phi, 0.98 * threshold))) << phi;
      EXPECT_FALSE(ray_blocked(field, options, 5, 6, ray(phi, 1.02 * threshold))) << phi;
    }
    // Away from the wall over level ground: a slightly rising ray escapes with clamp.
    if (borders == Borders::clamp) {
      EXPECT_FALSE(ray_blocked(field, options, 5, 6, ray(pi, 0.01)));
    }
  }
}

TEST(MonteCarloRay, ConcaveCellBlocksInItsInterior) {
  // Saddle cell [4,5]x[4,5] (S = 2 at (5,4) and (4,5)); from (3,3) toward phi = -pi/4 the surface
  // along the ray is 2 S s (1 - s) between two zero corners, so only the interior of the cell can
  // block: iff rise < S (3 sqrt2 - 4) (tangent from the origin, s = sqrt2 - 1).
  const HeightField field = make_field(9, 9, [](int col, int row) {
    return (col == 5 && row == 4) || (col == 4 && row == 5) ? 1.0 : 0.0;
  });
  const double threshold = 2 * (3 * std::sqrt(2.0) - 4);
  for (Borders borders : {Borders::wrap, Borders::clamp}) {
    Options options;
    options.borders = borders;
    options.depth = 2.0 / 9;
    EXPECT_TRUE(ray_blocked(field, options, 3, 3, ray(-pi / 4, 0.97 * threshold)));
    EXPECT_FALSE(ray_blocked(field, options, 3, 3, ray(-pi / 4, 1.03 * threshold)));
  }
}

TEST(MonteCarloRay, RangeEndingInsideTheFirstCell) {
  // Spike S = 2 at the diagonal neighbour (5,3) of (4,4); toward phi = 0.6 the first cell rises
  // as S cos(phi) sin(phi) t^2, so with R = 1 the ray is blocked iff rise < S cos(phi) sin(phi).
  const HeightField field =
      make_field(9, 9, [](int col, int row) { return col == 5 && row == 3 ? 1.0 : 0.0; });
  Options options;
  options.borders = Borders::clamp;
  options.depth = 2.0 / 9;
  options.max_distance = 1.0;
  const double threshold = 2 * std::cos(0.6) * std::sin(0.6);
  EXPECT_TRUE(ray_blocked(field, options, 4, 4, ray(0.6, 0.97 * threshold)));
  EXPECT_FALSE(ray_blocked(field, options, 4, 4, ray(0.6, 1.03 * threshold)));
}

TEST(MonteCarloRay, InclinedPlaneSplitsRaysAtItsSlope) {
  // Plane H = 0.25 x + 0.125 y (clamp, depth * width = 1): along azimuth phi it climbs
  // g(phi) = 0.25 cos phi + 0.125 sin phi per texel. Rays just above pass, just below are blocked.
  const int width = 16;
  const HeightField field = make_field(
      width, width, [&](int col, int row) { return 0.25 * col + 0.125 * (width - 1 - row); });
  Options options;
  options.borders = Borders::clamp;
  options.depth = 1.0 / width;
  for (int k = 0; k < 12; ++k) {
    const double phi = 2 * pi * (k + 0.25) / 12;
    const double g = 0.25 * std::cos(phi) + 0.125 * std::sin(phi);
    EXPECT_FALSE(ray_blocked(field, options, 7, 8, ray(phi, g + 0.01))) << phi;
    EXPECT_TRUE(ray_blocked(field, options, 7, 8, ray(phi, g - 0.01))) << phi;
  }
}

TEST(MonteCarloRay, RangeAndSeams) {
  // Spike of H = 5 at col 4; from col 1 a ray rising 0.1 per texel meets its ramp
  // H = 5 (t - 2) at t = 2 / 0.98 = 2.04: blocked with R = 2.5, not with R = 2.
  const HeightField spike = make_field(10, 3, [](int col, int) { return col == 4 ? 1.0 : 0.0; });
  for (Borders borders : {Borders::wrap, Borders::clamp}) {
    Options options;
    options.borders = borders;
    options.depth = 0.5;
    options.max_distance = 2.5;
    EXPECT_TRUE(ray_blocked(spike, options, 1, 1, ray(0.0, 0.1)));
    options.max_distance = 2.0;
    EXPECT_FALSE(ray_blocked(spike, options, 1, 1, ray(0.0, 0.1)));
  }
  // A spike next to the right edge, seen from col 1 looking left: clamp ends the ray at col 0,
  // wrap carries it across the seam to the spike at col 10 (t = 3, H = 2.4 > 0.3).
  const HeightField edge = make_field(12, 5, [](int col, int) { return col == 10 ? 1.0 : 0.0; });
  Options options;
  options.depth = 0.2;
  options.borders = Borders::clamp;
  EXPECT_FALSE(ray_blocked(edge, options, 1, 2, ray(pi, 0.1)));
  options.borders = Borders::wrap;
  EXPECT_TRUE(ray_blocked(edge, options, 1, 2, ray(pi, 0.1)));
}

// --- estimate_texel: the estimator ---------------------------------------------------------------

TEST(MonteCarloEstimate, UnoccludedTexelsGiveTheNormal) {
  // Nothing blocks: ao = 1 with zero spread; c = (3/2) E[omega] = N within 3 standard errors.
  // For cosine rays about (0,0,1): sd(1.5 omega_x) = 1.5 sqrt(1/4) = 0.75 (METHOD 6) and
  // sd(1.5 omega_z) = 1.5 sqrt(1/2 - 4/9) = 0.354; the reported errors match to 3%.
  const int rays = 40000;
  const HeightField flat = make_field(6, 6, [](int, int) { return 0.2; });
  for (Borders borders : {Borders::wrap, Borders::clamp}) {
    Options options;
    options.borders = borders;
    const Estimate e = estimate_texel(flat, options, 2, 3, rays, 42);
    EXPECT_EQ(e.ao, 1.0);
    EXPECT_EQ(e.ao_stderr, 0.0);
    const Vec3 expected_sd = {0.75, 0.75, 1.5 * std::sqrt(0.5 - 4.0 / 9.0)};
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(e.shadowed_normal[i], i == 2 ? 1.0 : 0.0, 3 * e.shadowed_normal_stderr[i]);
      EXPECT_NEAR(e.shadowed_normal_stderr[i] * std::sqrt(rays), expected_sd[i],
                  0.03 * expected_sd[i]);
    }
  }
  // A tilted plane with clamp borders: the rays are about N = normalize(-0.25, -0.125, 1).
  const HeightField plane =
      make_field(16, 16, [](int col, int row) { return 0.25 * col + 0.125 * (15 - row); });
  Options options;
  options.borders = Borders::clamp;
  options.depth = 1.0 / 16;
  const Vec3 n = normalized({-0.25, -0.125, 1.0});
  for (int texel : {0, 7, 15}) {
    const Estimate e = estimate_texel(plane, options, texel, 15 - texel, rays, 7);
    EXPECT_EQ(e.ao, 1.0);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(e.shadowed_normal[i], n[i], 3 * e.shadowed_normal_stderr[i]);
    }
  }
}

TEST(MonteCarloEstimate, FixedSeedsAreDeterministic) {
  const HeightField field =
      make_field(8, 8, [](int col, int row) { return (col * row) % 5 / 4.0; });
  Options options;
  options.depth = 0.1;
  const Estimate a = estimate_texel(field, options, 3, 4, 2000, 99);
  const Estimate b = estimate_texel(field, options, 3, 4, 2000, 99);
  const Estimate c = estimate_texel(field, options, 3, 4, 2000, 100);
  EXPECT_EQ(a.shadowed_normal, b.shadowed_normal);
  EXPECT_EQ(a.ao, b.ao);
  EXPECT_NE(a.shadowed_normal, c.shadowed_normal);  // a different seed draws different rays
}

// --- the reference against the ray caster
// ---------------------------------------------------------

struct MapCase {
  const char* name;
  HeightField field;
  double depth;
};

std::vector<MapCase> comparison_maps() {
  std::uint32_t state = 99;  // fixed-seed white noise in [0,1)
  auto noise = [&](int, int) {
    state = state * 1664525u + 1013904223u;
    return (state >> 8) / 16777216.0;
  };
  auto bumps = [](int col, int row) {
    auto g = [&](double x, double y, double s) {
      return std::exp(-((col - x) * (col - x) + (row - y) * (row - y)) / (2 * s * s));
    };
    return g(6, 7, 2.0) + 0.7 * g(14, 12, 1.5) + 0.5 * g(3, 16, 1.0) + 0.6 * g(19, 1, 2.0);
  };
  auto step = [](int col, int) { return col >= 8 ? 1.0 : 0.0; };
  std::vector<MapCase> maps;
  maps.push_back({"noise", make_field(14, 14, noise), 0.04});  // amplitude 0.56 texel
  maps.push_back({"bumps", make_field(20, 20, bumps), 0.1});   // up to 2 texels
  maps.push_back({"step", make_field(16, 12, step), 0.08});    // 1.28 texel wall
  maps.push_back({"cliff", make_field(16, 12, step), 1.0});    // 16 texel wall over one texel
  return maps;
}

TEST(MonteCarloVsReference, AgreeWithinNoise) {
  // 4 maps x 2 borders x (6 texels, plus one with R = 3): 56 texels, 224 compared values
  // (c_x, c_y, c_z, ao), 100000 rays each (standard error about 0.75 / 316 = 2.4e-3 for c).
  // - Aggregate: the mean of z^2 = ((reference - estimate) / stderr)^2 over all values with a
  //   nonzero stderr is 1 for pure noise (spread about 0.1 here); a bias of 0.6 standard errors
  //   on every value would raise it to 1.36. Asserted <= 1.4 (measured 0.91).
  // - Each value: 4 standard errors plus 1e-4 for the reference's quadrature in phi at D = 1024
  //   (measured against D = 16384 at these texels: at most 3.6e-6). 4 rather than 3: with 224
  //   values, 3 sigma is exceeded somewhere by chance for about every second choice of seeds
  //   (4 sigma: about 1.4%); the largest here is 2.95 sigma.
  // Seeds differ per texel and map so the comparisons are independent.
  const int rays = 100000;
  std::uint64_t seed = 1000;
  double sum_z2 = 0.0;
  int values = 0;
  auto compare = [&](double ref, double mc, double stderr_mc, const std::string& what) {
    EXPECT_NEAR(ref, mc, 4 * stderr_mc + 1e-4) << what;
    if (stderr_mc > 0.0) {
      const double z = (ref - mc) / stderr_mc;
      sum_z2 += z * z;
      ++values;
    }
  };
  for (const MapCase& map : comparison_maps()) {
    const int w = map.field.width;
    const int h = map.field.height;
    // Interior texels near features, an edge texel on each side and a corner.
    const int texels[][2] = {{w / 2, h / 2}, {7, 6},         {9, 4},
                             {0, 0},         {w - 1, h / 3}, {w / 3, h - 1}};
    for (Borders borders : {Borders::wrap, Borders::clamp}) {
      for (std::optional<double> range : {std::optional<double>{}, std::optional<double>{3.0}}) {
        Options options;
        options.borders = borders;
        options.depth = map.depth;
        options.directions = 1024;
        options.max_distance = range;
        for (const auto& texel : texels) {
          if (range && texel[0] != 7) continue;  // the limited range only at one texel per map
          const int col = texel[0], row = texel[1];
          const reference::TexelMaps ref = reference::bake_texel(map.field, options, col, row);
          const Estimate mc = estimate_texel(map.field, options, col, row, rays, ++seed);
          const std::string where =
              std::string(map.name) + (borders == Borders::wrap ? " wrap" : " clamp") +
              (range ? " R=3" : "") + " texel " + std::to_string(col) + "," + std::to_string(row);
          for (int i = 0; i < 3; ++i) {
            compare(ref.shadowed_normal[i], mc.shadowed_normal[i], mc.shadowed_normal_stderr[i],
                    where + " c[" + std::to_string(i) + "]");
          }
          compare(ref.ao, mc.ao, mc.ao_stderr, where + " ao");
        }
      }
    }
  }
  ASSERT_GT(values, 200);
  EXPECT_LE(sum_z2 / values, 1.4) << "systematic disagreement over " << values << " values";
}

TEST(MonteCarloVsReference, OcclusionIsReallyThere) {
  // Guard for the comparison above: at the foot of the cliff a good share of the sky is blocked
  // (a 16 texel wall one texel away hides nearly all of its side), so agreement is not vacuous.
  const std::vector<MapCase> maps = comparison_maps();
  const MapCase& cliff = maps[3];
  Options options;
  options.borders = Borders::clamp;
  options.depth = cliff.depth;
  const Estimate e = estimate_texel(cliff.field, options, 7, 6, 20000, 5);
  EXPECT_LT(e.ao, 0.7);
  EXPECT_LT(e.shadowed_normal[0], -0.2);  // c leans away from the wall (+x)
}

}  // namespace
}  // namespace hbake::monte_carlo
