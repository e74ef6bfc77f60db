// The CPU reference against the exact cases of METHOD.md 2-4 and 8. Expected values come from
// the method's definitions (worked out by hand in the comments), not from the code's output.
#include "bake/reference.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numbers>
#include <utility>
#include <vector>

#include "common/error.hpp"

namespace hbake::reference {
namespace {

constexpr double pi = std::numbers::pi;
constexpr double exact = 1e-12;  // METHOD 4: double-precision exact cases hold to ~1e-12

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

// Deterministic white noise in [0,1) (a small LCG, so the test owns its data).
HeightField noise_field(int width, int height, std::uint32_t seed) {
  std::uint32_t state = seed;
  return make_field(width, height, [&](int, int) {
    state = state * 1664525u + 1013904223u;
    return (state >> 8) / 16777216.0;
  });
}

void expect_vec_near(const Vec3& actual, const Vec3& expected, double tolerance) {
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(actual[i], expected[i], tolerance) << "component " << i;
}

Vec3 normalized(const Vec3& v) {
  const double length = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return {v[0] / length, v[1] / length, v[2] / length};
}

double length(const Vec3& v) {
  return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

std::vector<double> slopes_of(int directions, const std::function<double(double)>& tan_theta) {
  std::vector<double> slopes(static_cast<std::size_t>(directions));
  for (int k = 0; k < directions; ++k) {
    slopes[static_cast<std::size_t>(k)] = tan_theta(2.0 * pi * (k + 0.5) / directions);
  }
  return slopes;
}

// --- METHOD 4 exact checks on whole maps --------------------------------------------------------

TEST(ReferenceExact, FlatMapGivesNormalAndFullAo) {
  // Nothing rises above a flat texel: c = N = (0,0,1), ao = 1 for any D (subtractive form).
  const HeightField field = make_field(9, 7, [](int, int) { return 0.3; });
  for (Borders borders : {Borders::wrap, Borders::clamp}) {
    for (int directions : {4, 7, 32, 256}) {
      Options options;
      options.borders = borders;
      options.directions = directions;
      const std::vector<TexelMaps> maps = bake_all(field, options);
      ASSERT_EQ(maps.size(), field.values.size());
      for (const TexelMaps& m : maps) {
        expect_vec_near(m.normal, {0, 0, 1}, exact);
        expect_vec_near(m.shadowed_normal, {0, 0, 1}, exact);
        EXPECT_NEAR(m.ao, 1.0, exact);
        expect_vec_near(m.bent_cosine, {0, 0, 1}, exact);
        expect_vec_near(m.bent_uniform, {0, 0, 1}, exact);
      }
    }
  }
}

TEST(ReferenceExact, TiltedPlaneWithClampBordersIsUnoccluded) {
  // H = 0.25 x + 0.125 y + 1.5 in texel units (y = -row); depth * width = 1 and the samples are
  // multiples of 1/8, so the float input holds the plane exactly. A plane never rises above its
  // own tangent plane: c = N = normalize(-0.25, -0.125, 1), ao = 1, at interior and border texels.
  const int width = 16;
  const int height = 9;
  const HeightField field = make_field(width, height, [&](int col, int row) {
    return 0.25 * col + 0.125 * (height - 1 - row) + 0.5;
  });
  const Vec3 n = normalized({-0.25, -0.125, 1.0});
  for (int directions : {5, 64}) {
    Options options;
    options.borders = Borders::clamp;
    options.depth = 1.0 / width;
    options.directions = directions;
    const std::vector<TexelMaps> maps = bake_all(field, options);
    for (const TexelMaps& m : maps) {
      expect_vec_near(m.normal, n, exact);
      expect_vec_near(m.shadowed_normal, n, exact);
      EXPECT_NEAR(m.ao, 1.0, exact);
      expect_vec_near(m.bent_uniform, n, exact);
    }
  }
}

// --- normal_at (METHOD 2) ---------------------------------------------------------------------

TEST(ReferenceNormal, CentralDifferencesAndBorders) {
  // H = col^2 (depth * width = 1). dH/dx: interior ((c+1)^2 - (c-1)^2)/2 = 2c; clamp borders
  // one-sided: 1 at col 0, 2W-3 at col W-1; wrap col 0: (1 - (W-1)^2)/2.
  const int width = 6;
  const HeightField field = make_field(width, 3, [](int col, int) { return col * col; });
  Options options;
  options.depth = 1.0 / width;
  auto expected = [](double dh_dx) { return normalized({-dh_dx, 0.0, 1.0}); };
  options.borders = Borders::clamp;
  expect_vec_near(normal_at(field, options, 3, 1), expected(6.0), exact);
  expect_vec_near(normal_at(field, options, 0, 0), expected(1.0), exact);
  expect_vec_near(normal_at(field, options, width - 1, 2), expected(2.0 * width - 3.0), exact);
  options.borders = Borders::wrap;
  expect_vec_near(normal_at(field, options, 3, 1), expected(6.0), exact);
  expect_vec_near(normal_at(field, options, 0, 0), expected((1.0 - 25.0) / 2.0), exact);
  expect_vec_near(normal_at(field, options, width - 1, 0), expected((0.0 - 16.0) / 2.0), exact);
}

TEST(ReferenceNormal, YPointsUpTheImageAndSizeOneAxesAreFlat) {
  // H = 0.5 row: height grows down the image, so dH/dy = -0.5 and N leans toward +y.
  // The map is one texel wide: zero slope along x (clamp: by rule; wrap: H(0) - H(0)).
  const HeightField field = make_field(1, 5, [](int, int row) { return 0.5 * row; });
  Options options;
  options.depth = 1.0;  // depth * width = 1
  for (Borders borders : {Borders::clamp, Borders::wrap}) {
    options.borders = borders;
    expect_vec_near(normal_at(field, options, 0, 2), normalized({0.0, 0.5, 1.0}), exact);
  }
  options.borders = Borders::clamp;  // one-sided at the top row: (H(1) - H(0)) / 1
  expect_vec_near(normal_at(field, options, 0, 0), normalized({0.0, 0.5, 1.0}), exact);
  // One texel high with clamp: zero slope along y whatever the heights.
  const HeightField row_field = make_field(4, 1, [](int col, int) { return 0.25 * col; });
  options.borders = Borders::clamp;
  options.depth = 0.25;
  expect_vec_near(normal_at(row_field, options, 1, 0), normalized({-0.25, 0.0, 1.0}), exact);
}

// --- integrate_slices (METHOD 4) ----------------------------------------------------------------

TEST(ReferenceSlices, UniformThirtyDegreeHorizonIsTheRoundPit) {
  // METHOD 4: flat texel, uniform horizon 30 deg: c = (0,0,1 - sin^3) = (0,0,0.875),
  // ao = cos^2 = 0.75, for any D (the integrand does not depend on phi).
  const double slope = std::tan(pi / 6.0);
  for (int directions : {2, 3, 4, 7, 32, 256, 1024}) {
    const TexelMaps m = integrate_slices({0, 0, 1}, std::vector<double>(directions, slope));
    expect_vec_near(m.shadowed_normal, {0, 0, 0.875}, exact);
    EXPECT_NEAR(m.ao, 0.75, exact);
    expect_vec_near(m.bent_cosine, {0, 0, 1}, exact);
    expect_vec_near(m.bent_uniform, {0, 0, 1}, exact);
  }
}

TEST(ReferenceSlices, UniformHorizonsAreIndependentOfD) {
  // For N = (0,0,1) and any uniform horizon theta: c_z = 1 - sin^3(max(theta,0)),
  // ao = cos^2(max(theta,0)); below the tangent plane nothing is occluded (theta2 >= theta1).
  for (double degrees : {-60.0, -20.0, 0.0, 10.0, 45.0, 80.0, 89.0}) {
    const double theta = degrees * pi / 180.0;
    const double occluding = std::max(theta, 0.0);
    const double s = std::sin(occluding);
    for (int directions : {2, 3, 5, 8, 64, 333}) {
      const TexelMaps m =
          integrate_slices({0, 0, 1}, std::vector<double>(directions, std::tan(theta)));
      expect_vec_near(m.shadowed_normal, {0, 0, 1 - s * s * s}, exact);
      EXPECT_NEAR(m.ao, std::cos(occluding) * std::cos(occluding), exact);
    }
  }
}

TEST(ReferenceSlices, NoSampleAndFullEnclosure) {
  // Slope -inf (no sample) is theta_h = -pi/2: unoccluded, c = N exactly even for a tilted N.
  const Vec3 n = normalized({0.4, -0.3, 1.0});
  const double none = -std::numeric_limits<double>::infinity();
  const TexelMaps open = integrate_slices(n, std::vector<double>(16, none));
  expect_vec_near(open.shadowed_normal, n, exact);
  EXPECT_NEAR(open.ao, 1.0, exact);
  // A vertical wall all around (slope +inf, theta_h = pi/2) occludes everything: c = 0, ao = 0.
  const TexelMaps closed =
      integrate_slices({0, 0, 1}, std::vector<double>(16, std::numeric_limits<double>::infinity()));
  expect_vec_near(closed.shadowed_normal, {0, 0, 0}, exact);
  EXPECT_NEAR(closed.ao, 0.0, exact);
}

TEST(ReferenceSlices, MatchesDirectQuadratureOfTheDefinition) {
  // Equation (1) integrated directly over the visible part of each slice,
  // theta in [max(theta_N, theta_h), pi/2], with composite Simpson in theta (error ~h^4 ~ 1e-13),
  // against the closed-form subtractive sums: exercises every term of M, A, U with a != 0.
  const Vec3 n = normalized({0.35, -0.5, 1.0});
  const int directions = 48;
  const std::vector<double> slopes =
      slopes_of(directions, [](double phi) { return 0.1 + 0.6 * std::sin(2 * phi + 0.3); });
  const double dphi = 2 * pi / directions;
  Vec3 c{0, 0, 0}, bent{0, 0, 0};
  double ao = 0;
  for (int k = 0; k < directions; ++k) {
    const double phi = 2 * pi * (k + 0.5) / directions;
    const double a = n[0] * std::cos(phi) + n[1] * std::sin(phi);
    const double lo =
        std::max(std::atan2(-a, n[2]), std::atan(slopes[static_cast<std::size_t>(k)]));
    const int intervals = 2000;
    const double h = (pi / 2 - lo) / intervals;
    for (int i = 0; i <= intervals; ++i) {
      const double theta = lo + i * h;
      const double weight = (i == 0 || i == intervals) ? 1.0 : (i % 2 ? 4.0 : 2.0);
      const Vec3 omega = {std::cos(theta) * std::cos(phi), std::cos(theta) * std::sin(phi),
                          std::sin(theta)};
      const double cosine = omega[0] * n[0] + omega[1] * n[1] + omega[2] * n[2];
      const double w = weight * h / 3.0 * std::cos(theta) * dphi;  // d omega = cos theta
      for (int j = 0; j < 3; ++j) {
        c[j] += 3.0 / (2.0 * pi) * w * cosine * omega[j];
        bent[j] += w * omega[j];
      }
      ao += w * cosine / pi;
    }
  }
  const TexelMaps m = integrate_slices(n, slopes);
  expect_vec_near(m.shadowed_normal, c, 1e-10);
  EXPECT_NEAR(m.ao, ao, 1e-10);
  expect_vec_near(m.bent_uniform, normalized(bent), 1e-10);
  expect_vec_near(m.bent_cosine, normalized(c), 1e-10);
  EXPECT_LT(m.ao, 0.95);  // the case really occludes
}

TEST(ReferenceSlices, ErrorFallsFourfoldPerDoublingOfD) {
  // METHOD 4: the midpoint rule in phi has O(D^-2) error where the slice integrand has kinks.
  // Kinks of |sin phi| sit at phi = 0 and pi, which are cell boundaries of phi_k = 2pi(k+1/2)/D
  // for every even D, so the leading Euler-Maclaurin term is clean; the horizon (>= 16.7 deg)
  // stays above the tangent plane (theta_N <= 10.3 deg) so no other kinks move with D.
  // Errors against D = 4096 (its own error is ~0.4% of the D = 256 error). Ratio in [3.5, 4.5].
  const Vec3 n = normalized({0.15, -0.1, 1.0});
  auto horizon = [](double phi) {
    return 0.45 + 0.15 * std::cos(3 * phi) + 0.2 * std::abs(std::sin(phi));
  };
  const TexelMaps dense = integrate_slices(n, slopes_of(4096, horizon));
  auto errors = [&](int directions) {
    const TexelMaps m = integrate_slices(n, slopes_of(directions, horizon));
    const Vec3 dc = {m.shadowed_normal[0] - dense.shadowed_normal[0],
                     m.shadowed_normal[1] - dense.shadowed_normal[1],
                     m.shadowed_normal[2] - dense.shadowed_normal[2]};
    return std::pair{length(dc), std::abs(m.ao - dense.ao)};
  };
  auto previous = errors(32);
  EXPECT_GT(previous.first, 1e-5);  // far above the dense reference's own error
  for (int directions : {64, 128, 256}) {
    const auto current = errors(directions);
    EXPECT_GE(previous.first / current.first, 3.5) << "c, D = " << directions;
    EXPECT_LE(previous.first / current.first, 4.5) << "c, D = " << directions;
    EXPECT_GE(previous.second / current.second, 3.5) << "ao, D = " << directions;
    EXPECT_LE(previous.second / current.second, 4.5) << "ao, D = " << directions;
    previous = current;
  }
}

// --- horizon_slope: exact geometry (METHOD 3) ---------------------------------------------------

TEST(ReferenceHorizon, OneTexelSpikeIsNeverMissed) {
  // A spike of H = 1 * depth * width = 2.25 texels at (4,4) on a zero map.
  const HeightField field =
      make_field(9, 9, [](int col, int row) { return col == 4 && row == 4 ? 1.0 : 0.0; });
  const double spike = 1.0 * 0.25 * 9;
  for (Borders borders : {Borders::clamp, Borders::wrap}) {
    Options options;
    options.borders = borders;
    options.depth = 0.25;
    // Along the axes from a neighbour: the peak is at t = 1, slope = spike / 1.
    EXPECT_DOUBLE_EQ(horizon_slope(field, options, 3, 4, 0.0), spike);
    EXPECT_DOUBLE_EQ(horizon_slope(field, options, 5, 4, pi), spike);
    EXPECT_DOUBLE_EQ(horizon_slope(field, options, 4, 5, pi / 2), spike);  // up the image
    EXPECT_DOUBLE_EQ(horizon_slope(field, options, 4, 3, -pi / 2), spike);
    // Two texels away: spike / 2.
    EXPECT_DOUBLE_EQ(horizon_slope(field, options, 2, 4, 0.0), spike / 2);
    // Diagonally through the corner (4,4) at t = sqrt 2 (the ray passes exactly over it).
    EXPECT_NEAR(horizon_slope(field, options, 3, 5, pi / 4), spike / std::sqrt(2.0), exact);
    // Looking away from the spike, along the axis at the neighbour of the spike: nothing rises.
    const double away = horizon_slope(field, options, 4, 5, -pi / 2);
    if (borders == Borders::wrap) {
      EXPECT_DOUBLE_EQ(away, spike / 8);  // down the image, across the seam: the spike 8 rows on
    } else {
      EXPECT_NEAR(away, 0.0, exact);
    }
  }
}

TEST(ReferenceHorizon, StepEdge) {
  // Columns >= 5 at H = 0.5 * 0.2 * 12 = 1.2 texels, the rest at 0; the bilinear surface ramps
  // from col 4 to col 5. Clamp borders.
  const HeightField field = make_field(12, 6, [](int col, int) { return col >= 5 ? 0.5 : 0.0; });
  Options options;
  options.borders = Borders::clamp;
  options.depth = 0.2;
  const double top = 0.5 * 0.2 * 12;
  // From col 2 toward +x: H(t) = top (t - 2) on [2,3] then top: sup of H/t is top/3 at col 5.
  EXPECT_NEAR(horizon_slope(field, options, 2, 3, 0.0), top / 3, exact);
  // From the step's upper edge (col 5) looking down the ramp toward -x: (H - top)/t is -top on
  // (0,1] and -top/t after, so the sup is at the border, t = 5.
  EXPECT_NEAR(horizon_slope(field, options, 5, 3, pi), -top / 5, exact);
  // One texel back on the plateau: level for t in (0,1], then it drops: sup = 0.
  EXPECT_NEAR(horizon_slope(field, options, 6, 3, pi), 0.0, exact);
  // From the foot (col 4) toward +x the ramp itself: slope top / 1 on all of (0,1].
  EXPECT_NEAR(horizon_slope(field, options, 4, 3, 0.0), top, exact);
}

// Saddle cell [4,5]x[4,5]: S at (5,4) and (4,5), 0 elsewhere. From (3,3) along phi = -pi/4 the
// ray enters it at t = sqrt2 and runs along its diagonal, where H = 2 S s (1 - s), s = t/sqrt2 - 1.
// The sup of H/t is interior: s^2 + 2s - 1 = 0, s = sqrt2 - 1, slope S (3 sqrt2 - 4).
HeightField saddle_field() {
  return make_field(9, 9, [](int col, int row) {
    return (col == 5 && row == 4) || (col == 4 && row == 5) ? 1.0 : 0.0;
  });
}

TEST(ReferenceHorizon, InteriorMaximumInsideACell) {
  for (Borders borders : {Borders::clamp, Borders::wrap}) {
    Options options;
    options.borders = borders;
    options.depth = 2.0 / 9;  // S = 2 texels
    EXPECT_NEAR(horizon_slope(saddle_field(), options, 3, 3, -pi / 4), 2 * (3 * std::sqrt(2.0) - 4),
                exact);
  }
}

TEST(ReferenceHorizon, RangeEndingInsideTheFirstCell) {
  // Spike S at the diagonal neighbour (5,3) of (4,4). Toward phi = 0.6 the first cell has
  // H = S (t cos phi)(t sin phi): (H - H0)/t = S cos phi sin phi t grows, so with R = 1 the sup
  // is at t = 1. (Unlimited, clamp: the sup is where the ray leaves that cell, t = 1/cos phi.)
  const HeightField field =
      make_field(9, 9, [](int col, int row) { return col == 5 && row == 3 ? 1.0 : 0.0; });
  Options options;
  options.borders = Borders::clamp;
  options.depth = 2.0 / 9;  // S = 2 texels
  options.max_distance = 1.0;
  EXPECT_NEAR(horizon_slope(field, options, 4, 4, 0.6), 2 * std::cos(0.6) * std::sin(0.6), exact);
  options.max_distance.reset();
  EXPECT_NEAR(horizon_slope(field, options, 4, 4, 0.6), 2 * std::sin(0.6), exact);
}

TEST(ReferenceHorizon, InclinedPlaneSlopeIsTheGradientAlongD) {
  // Plane H = 0.25 x + 0.125 y (exact in float, depth * width = 1): the ratio
  // (H(p+td) - H(p))/t = 0.25 cos phi + 0.125 sin phi for every t.
  const int width = 16;
  const HeightField field = make_field(
      width, width, [&](int col, int row) { return 0.25 * col + 0.125 * (width - 1 - row); });
  Options options;
  options.borders = Borders::clamp;
  options.depth = 1.0 / width;
  for (int k = 0; k < 24; ++k) {
    const double phi = 2 * pi * (k + 0.3) / 24;
    const double expected = 0.25 * std::cos(phi) + 0.125 * std::sin(phi);
    EXPECT_NEAR(horizon_slope(field, options, 7, 8, phi), expected, exact) << "phi " << phi;
  }
}

TEST(ReferenceHorizon, WrapMaximumSeesNothingAbove) {
  // With wrap and unlimited range theta_h >= 0 (METHOD 3), and the single highest texel has
  // nothing above it, so its horizon is exactly 0 in every direction.
  HeightField field = noise_field(13, 11, 7u);
  for (float& v : field.values) v *= 0.5f;
  field.values[5 * 13 + 6] = 1.0f;
  Options options;
  options.borders = Borders::wrap;
  options.depth = 0.1;
  for (int k = 0; k < 64; ++k) {
    EXPECT_EQ(horizon_slope(field, options, 6, 5, 2 * pi * (k + 0.5) / 64), 0.0) << k;
  }
  // Every other texel: >= 0 in every direction.
  for (int row = 0; row < field.height; row += 2) {
    for (int col = 0; col < field.width; col += 3) {
      for (int k = 0; k < 16; ++k) {
        EXPECT_GE(horizon_slope(field, options, col, row, 2 * pi * (k + 0.5) / 16), 0.0);
      }
    }
  }
}

TEST(ReferenceHorizon, ClampBorderPointingOutwardHasNoSample) {
  const HeightField field = noise_field(8, 6, 3u);
  Options options;
  options.borders = Borders::clamp;
  const double none = -std::numeric_limits<double>::infinity();
  EXPECT_EQ(horizon_slope(field, options, 0, 3, pi), none);             // left edge, -x
  EXPECT_EQ(horizon_slope(field, options, 7, 2, 0.3), none);            // right edge, +x side
  EXPECT_EQ(horizon_slope(field, options, 4, 0, pi / 2), none);         // top edge, up
  EXPECT_EQ(horizon_slope(field, options, 4, 5, -pi / 2 + 0.2), none);  // bottom edge, down
  EXPECT_EQ(horizon_slope(field, options, 0, 0, 3 * pi / 4), none);     // corner
  // Along the border edge itself the surface exists: a sample is found.
  EXPECT_GT(horizon_slope(field, options, 0, 0, 0.0), none);
  // With wrap the same rays cross the seam and see the far side.
  options.borders = Borders::wrap;
  EXPECT_GE(horizon_slope(field, options, 0, 3, pi), 0.0);
}

TEST(ReferenceHorizon, MaxDistanceLimitsTheReach) {
  // Spike H = 1 * 0.5 * 10 = 5 texels at col 4; the viewer at col 1 sees it at t = 3.
  const HeightField field = make_field(10, 3, [](int col, int) { return col == 4 ? 1.0 : 0.0; });
  for (Borders borders : {Borders::clamp, Borders::wrap}) {
    Options options;
    options.borders = borders;
    options.depth = 0.5;
    options.max_distance = 3.0;
    EXPECT_NEAR(horizon_slope(field, options, 1, 1, 0.0), 5.0 / 3, exact);
    // R = 2.5 ends half-way up the ramp from col 3 to col 4, where H = 5 (t - 2) and the ratio
    // 5 (t - 2) / t grows with t: sup at t = 2.5 is 2.5 / 2.5 = 1.
    options.max_distance = 2.5;
    EXPECT_NEAR(horizon_slope(field, options, 1, 1, 0.0), 1.0, exact);
    // R = 2 stops at the foot of the ramp: level ground, slope 0.
    options.max_distance = 2.0;
    EXPECT_NEAR(horizon_slope(field, options, 1, 1, 0.0), 0.0, exact);
  }
}

// Brute force: the sup of (H(p+td) - H(p))/t sampled every 1e-3 texel, with the test's own
// bilinear lookup. The exact walk must be >= every sample and within a small gap of their max.
double sampled_horizon(const HeightField& field, const Options& options, int col, int row,
                       double phi, double range) {
  const double scale = options.depth * field.width;
  auto sample = [&](long long c, long long r) {
    if (options.borders == Borders::wrap) {
      c = ((c % field.width) + field.width) % field.width;
      r = ((r % field.height) + field.height) % field.height;
    } else {
      c = std::clamp<long long>(c, 0, field.width - 1);
      r = std::clamp<long long>(r, 0, field.height - 1);
    }
    return field.values[static_cast<std::size_t>(r * field.width + c)] * scale;
  };
  auto surface = [&](double u, double v) {
    const double i = std::floor(u), j = std::floor(v);
    const double fu = u - i, fv = v - j;
    const auto ci = static_cast<long long>(i), cj = static_cast<long long>(j);
    return (1 - fu) * (1 - fv) * sample(ci, cj) + fu * (1 - fv) * sample(ci + 1, cj) +
           (1 - fu) * fv * sample(ci, cj + 1) + fu * fv * sample(ci + 1, cj + 1);
  };
  const double h0 = sample(col, row);
  double best = -std::numeric_limits<double>::infinity();
  for (double t = 1e-3; t <= range; t += 1e-3) {
    const double u = col + t * std::cos(phi), v = row - t * std::sin(phi);
    if (options.borders == Borders::clamp &&
        (u < 0 || v < 0 || u > field.width - 1 || v > field.height - 1)) {
      break;
    }
    best = std::max(best, (surface(u, v) - h0) / t);
  }
  return best;
}

TEST(ReferenceHorizon, ExactWalkBoundsDenseSampling) {
  // Sampling can only under-estimate the sup; the gap closes like (step * |slope'|), here well
  // under 2e-3 for noise of amplitude 0.8 texel (depth 0.05 on a 16 wide map).
  const HeightField field = noise_field(16, 12, 11u);
  for (Borders borders : {Borders::clamp, Borders::wrap}) {
    Options options;
    options.borders = borders;
    options.depth = 0.05;
    options.max_distance = 20.0;  // with wrap: crosses the seams
    for (int row = 0; row < field.height; row += 5) {
      for (int col = 0; col < field.width; col += 5) {
        for (int k = 0; k < 12; ++k) {
          const double phi = 2 * pi * (k + 0.37) / 12;
          const double walked = horizon_slope(field, options, col, row, phi);
          const double sampled = sampled_horizon(field, options, col, row, phi, 20.0);
          if (sampled == -std::numeric_limits<double>::infinity()) {
            EXPECT_EQ(walked, sampled);
            continue;
          }
          EXPECT_GE(walked, sampled - exact) << col << "," << row << " phi " << phi;
          EXPECT_LE(walked, sampled + 2e-3) << col << "," << row << " phi " << phi;
        }
      }
    }
  }
}

// --- whole-map properties (METHOD 1, 2, 8) ------------------------------------------------------

TEST(ReferenceMaps, WrapBakeIsShiftInvariant) {
  // wrap: a cyclic shift of the input shifts every output map (no seams anywhere).
  const HeightField field = noise_field(10, 8, 5u);
  const int dx = 3, dy = 5;
  HeightField shifted = field;
  for (int row = 0; row < field.height; ++row) {
    for (int col = 0; col < field.width; ++col) {
      shifted.values[static_cast<std::size_t>(((row + dy) % 8) * 10 + (col + dx) % 10)] =
          field.values[static_cast<std::size_t>(row * 10 + col)];
    }
  }
  Options options;
  options.borders = Borders::wrap;
  options.depth = 0.08;
  options.directions = 32;
  const auto a = bake_all(field, options);
  const auto b = bake_all(shifted, options);
  for (int row = 0; row < field.height; ++row) {
    for (int col = 0; col < field.width; ++col) {
      const TexelMaps& ma = a[static_cast<std::size_t>(row * 10 + col)];
      const TexelMaps& mb = b[static_cast<std::size_t>(((row + dy) % 8) * 10 + (col + dx) % 10)];
      expect_vec_near(mb.shadowed_normal, ma.shadowed_normal, exact);
      EXPECT_NEAR(mb.ao, ma.ao, exact);
      expect_vec_near(mb.bent_uniform, ma.bent_uniform, exact);
    }
  }
}

TEST(ReferenceMaps, BoundsHoldForTinyHugeAndDegenerateMaps) {
  // |c| <= 1, 0 <= ao <= 1, unit bent normals, finite everywhere; depth from 1e-6 to 1e3 and
  // 1x1, 1xN, Nx1, non-power-of-two maps (D = 256).
  struct Case {
    int width, height;
    double depth;
  };
  for (const Case& k : {Case{7, 5, 1e-6}, Case{7, 5, 1e3}, Case{1, 1, 0.1}, Case{1, 6, 0.1},
                        Case{6, 1, 0.1}, Case{3, 2, 0.5}}) {
    const HeightField field = noise_field(k.width, k.height, 17u);
    for (Borders borders : {Borders::clamp, Borders::wrap}) {
      Options options;
      options.borders = borders;
      options.depth = k.depth;
      options.directions = 256;
      for (const TexelMaps& m : bake_all(field, options)) {
        EXPECT_TRUE(std::isfinite(m.ao));
        EXPECT_LE(length(m.shadowed_normal), 1.0 + exact);
        // The subtractive form removes the occluded part from the exact unoccluded answer; when
        // N is nearly horizontal (n_z ~ 2e-4 at depth 1e3) and almost all is occluded, the
        // midpoint rule in phi leaves an O(D^-2) error: ao reaches -2.4e-5 at D = 256
        // (-2.8e-3 at D = 24). Allow 1e-4 below 0.
        EXPECT_GE(m.ao, -1e-4);
        EXPECT_LE(m.ao, 1.0 + exact);
        EXPECT_NEAR(length(m.bent_cosine), 1.0, exact);
        EXPECT_NEAR(length(m.bent_uniform), 1.0, exact);
        EXPECT_NEAR(length(m.normal), 1.0, exact);
        if (k.depth == 1e-6) {
          // Nearly flat: c = N to first order in the height amplitude (7e-6 texels).
          expect_vec_near(m.shadowed_normal, {0, 0, 1}, 1e-4);
        }
      }
    }
  }
  // A 1x1 map is flat: with wrap every horizon is 0, with clamp there is no sample at all.
  const HeightField single = make_field(1, 1, [](int, int) { return 0.7; });
  for (Borders borders : {Borders::clamp, Borders::wrap}) {
    Options options;
    options.borders = borders;
    options.directions = 8;
    const TexelMaps m = bake_texel(single, options, 0, 0);
    expect_vec_near(m.shadowed_normal, {0, 0, 1}, exact);
    EXPECT_NEAR(m.ao, 1.0, exact);
  }
}

TEST(ReferenceMaps, NonFiniteInputIsRejected) {
  // METHOD 8: NaN/Inf heights give a clear error, never NaN maps.
  for (float bad :
       {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    HeightField field = make_field(4, 4, [](int, int) { return 0.5; });
    field.values[5] = bad;
    try {
      bake_all(field, Options{});
      ADD_FAILURE() << "no error for " << bad;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::non_finite);
    }
  }
}

TEST(ReferenceMaps, InfiniteMaxDistanceMeansUnlimited) {
  const HeightField field = noise_field(8, 8, 29u);
  for (Borders borders : {Borders::clamp, Borders::wrap}) {
    Options unlimited;
    unlimited.borders = borders;
    Options infinite = unlimited;
    infinite.max_distance = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 8; ++k) {
      const double phi = 2 * pi * (k + 0.5) / 8;
      EXPECT_EQ(horizon_slope(field, infinite, 3, 2, phi),
                horizon_slope(field, unlimited, 3, 2, phi));
    }
  }
}

TEST(ReferenceMaps, PerTexelPreparedAndWholeMapCallsAgree) {
  const HeightField field = noise_field(9, 7, 23u);
  Options options;
  options.borders = Borders::clamp;
  options.directions = 16;
  const auto all = bake_all(field, options);
  for (int row : {0, 3, 6}) {
    for (int col : {0, 4, 8}) {
      const TexelMaps one = bake_texel(field, options, col, row);
      const TexelMaps& m = all[static_cast<std::size_t>(row * 9 + col)];
      expect_vec_near(one.shadowed_normal, m.shadowed_normal, 0.0);
      EXPECT_EQ(one.ao, m.ao);
      const PreparedMap prepared(field, options);
      const TexelMaps from_prepared = bake_texel(prepared, col, row);
      expect_vec_near(from_prepared.shadowed_normal, m.shadowed_normal, 0.0);
      EXPECT_EQ(from_prepared.ao, m.ao);
      expect_vec_near(normal_at(prepared, col, row), m.normal, 0.0);
      // horizon_slopes is horizon_slope at phi_k = 2 pi (k + 1/2) / D.
      const std::vector<double> slopes = horizon_slopes(field, options, col, row);
      ASSERT_EQ(slopes.size(), 16u);
      for (int k = 0; k < 16; ++k) {
        EXPECT_EQ(slopes[static_cast<std::size_t>(k)],
                  horizon_slope(field, options, col, row, 2 * pi * (k + 0.5) / 16));
      }
    }
  }
}

// --- rnm: self-shadowed radiosity normal map weights (METHOD 5) --------------------------------

TEST(ReferenceRnm, FlatUnshadowedIsOneOverRootThreeAndZenithSumsToOne) {
  const double none = -std::numeric_limits<double>::infinity();
  for (SliceQuadrature q : {SliceQuadrature::consistent, SliceQuadrature::subtractive})
    for (int directions : {3, 4, 7, 32, 1024})
      for (double slope : {none, -0.5, 0.0}) {
        const TexelMaps m = integrate_slices({0, 0, 1}, std::vector<double>(directions, slope), q);
        double zenith = 0.0;
        for (std::size_t i = 0; i < 3; ++i) {
          EXPECT_NEAR(m.rnm[i], 1.0 / std::sqrt(3.0), exact);
          EXPECT_NEAR(m.rnm_classic[i], 1.0 / std::sqrt(3.0), exact);
          zenith += m.rnm[i] * std::max(0.0, rnm_basis()[i][2]);  // L = (0, 0, 1)
        }
        EXPECT_NEAR(zenith, 1.0, exact);
      }
}

TEST(ReferenceRnm, BasisIsOrthonormalAndClassicIsTheClampedProjection) {
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t j = 0; j < 3; ++j) {
      const auto& a = rnm_basis()[i];
      const auto& b = rnm_basis()[j];
      EXPECT_NEAR(a[0] * b[0] + a[1] * b[1] + a[2] * b[2], i == j ? 1.0 : 0.0, exact);
    }
  const Vec3 n = normalized({0.9, -0.2, 0.4});
  const Vec3 w = rnm_classic(n);
  for (std::size_t i = 0; i < 3; ++i) {
    const auto& b = rnm_basis()[i];
    EXPECT_EQ(w[i], std::max(0.0, n[0] * b[0] + n[1] * b[1] + n[2] * b[2]));
  }
}

TEST(ReferenceRnm, FullEnclosureIsZeroAndBothQuadraturesConverge) {
  const TexelMaps closed =
      integrate_slices({0, 0, 1}, std::vector<double>(16, std::numeric_limits<double>::infinity()));
  expect_vec_near(closed.rnm, {0, 0, 0}, exact);
  // A tilted normal and an arbitrary horizon: the consistent form (whole lobe by the same
  // D-point sum) and the subtractive one (whole lobe exact) agree as D grows.
  const Vec3 n = normalized({0.5, 0.3, 1.0});
  auto horizon = [](double phi) { return 0.4 + 0.3 * std::sin(3 * phi) + 0.2 * std::cos(phi); };
  auto at_d = [&](int d, SliceQuadrature q) {
    std::vector<double> slopes(static_cast<std::size_t>(d));
    for (int k = 0; k < d; ++k)
      slopes[static_cast<std::size_t>(k)] = horizon(2 * pi * (k + 0.5) / d);
    return integrate_slices(n, slopes, q).rnm;
  };
  const Vec3 dense = at_d(8192, SliceQuadrature::subtractive);
  expect_vec_near(at_d(8192, SliceQuadrature::consistent), dense, 1e-6);
  expect_vec_near(at_d(256, SliceQuadrature::consistent), dense, 1e-4);
}

TEST(ReferenceRnm, ClosedFormMatchesMonteCarloOfTheDefinition) {
  // w_i = max(0, N.b_i) * int_{z>0} V max(0, omega.b_i) / int_{z>0} max(0, omega.b_i), with V = 1
  // above max(theta_N, theta_h): estimated by cosine-distributed directions about b_i (the
  // estimator of the ratio is the visible fraction of the samples with z > 0 ... times the lobe
  // integral pi over the lobe's z > 0 part pi (1 + b_z) / 2), fixed seed.
  const Vec3 n = normalized({0.35, -0.25, 1.0});
  const double theta_h = 0.3;  // uniform horizon: the slice sums are exact up to D quadrature
  const TexelMaps m = integrate_slices(n, std::vector<double>(4096, std::tan(theta_h)));
  std::uint64_t state = 12345;
  auto uniform = [&] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) * 0x1.0p-53;
  };
  const int samples = 400000;
  for (std::size_t i = 0; i < 3; ++i) {
    const Vec3& b = rnm_basis()[i];
    // Orthonormal frame about b.
    const Vec3 t = normalized({b[2], 0.0, -b[0]});
    const Vec3 s{b[1] * t[2] - b[2] * t[1], b[2] * t[0] - b[0] * t[2], b[0] * t[1] - b[1] * t[0]};
    int visible = 0;
    for (int k = 0; k < samples; ++k) {
      const double r = std::sqrt(uniform()), a = 2 * pi * uniform();
      const double x = r * std::cos(a), y = r * std::sin(a), z = std::sqrt(1 - r * r);
      const Vec3 w{x * t[0] + y * s[0] + z * b[0], x * t[1] + y * s[1] + z * b[1],
                   x * t[2] + y * s[2] + z * b[2]};
      if (w[2] <= 0.0) continue;
      const double elevation = std::asin(std::clamp(w[2], -1.0, 1.0));
      const double phi = std::atan2(w[1], w[0]);
      const double an = n[0] * std::cos(phi) + n[1] * std::sin(phi);
      if (elevation > std::max(std::atan2(-an, n[2]), theta_h)) ++visible;
    }
    const double estimate = rnm_classic(n)[i] * pi * visible / samples / rnm_lobe_integral();
    EXPECT_NEAR(m.rnm[i], estimate, 3e-3) << "lobe " << i;
    EXPECT_LT(m.rnm[i], rnm_classic(n)[i]);
  }
}

}  // namespace
}  // namespace hbake::reference
