// The reference's closed-form slice integration (METHOD 4, 5 and 9): a texel's maps from its
// normal and its horizon slopes. The surface, its exact horizons and the walks over it are in
// reference.cpp.
#include "bake/reference.hpp"

#include "bake/rnm_basis.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>

#include "common/error.hpp"

namespace hbake::reference {

namespace {

constexpr double pi = std::numbers::pi;
constexpr double infinity = std::numeric_limits<double>::infinity();

Vec3 normalized_or(const Vec3& v, const Vec3& fallback) {
  const double length = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (!(length > 0.0)) return fallback;  // fully occluded: no direction to report
  return {v[0] / length, v[1] / length, v[2] / length};
}

// Integrals over theta in [theta1, theta2] of one slice (METHOD 4), summed over the slices:
// the occluded part, and (for the consistent form) the whole front half [theta_N, pi/2].
struct Sums {
  double m_x = 0.0, m_y = 0.0, m_z = 0.0;  // integral of (omega . N) omega
  double cosine = 0.0;                     // integral of (omega . N)
  double u_x = 0.0, u_y = 0.0, u_z = 0.0;  // integral of omega
};

// Every slice's integrals of one texel, summed over the D azimuths.
struct SliceTotals {
  Sums occluded, whole;
  // rnm: per basis lobe, the integral of (omega . b) cos over the occluded part of
  // [max(0, theta_b), pi/2] (below max(theta_N, theta_h)), and over all of it.
  double rnm_occluded[3] = {0.0, 0.0, 0.0}, rnm_whole[3] = {0.0, 0.0, 0.0};
};

// One rnm lobe's slice: the integral of (omega . b) cos over [theta1, theta2], a = b's component
// along the slice.
double lobe_integral(double a, double bz, double theta1, double theta2) {
  if (!(theta2 > theta1)) return 0.0;
  const double ur =
      (theta2 - theta1) / 2.0 + (std::sin(2.0 * theta2) - std::sin(2.0 * theta1)) / 4.0;
  const double uz =
      (std::sin(theta2) * std::sin(theta2) - std::sin(theta1) * std::sin(theta1)) / 2.0;
  return a * ur + bz * uz;
}

// Adds one slice's integrals over [theta1, theta2]; its A is kept in [low, high] and returned.
double add_slice(Sums& sum, double a, double nz_, double cos_phi, double sin_phi, double theta1,
                 double theta2, double low, double high) {
  const double s1 = std::sin(theta1), c1 = std::cos(theta1);
  const double s2 = std::sin(theta2), c2 = std::cos(theta2);
  const double mz =
      a * (c1 * c1 * c1 - c2 * c2 * c2) / 3.0 + nz_ * (s2 * s2 * s2 - s1 * s1 * s1) / 3.0;
  const double mr = a * ((s2 - s2 * s2 * s2 / 3.0) - (s1 - s1 * s1 * s1 / 3.0)) +
                    nz_ * (c1 * c1 * c1 - c2 * c2 * c2) / 3.0;
  const double ur =
      (theta2 - theta1) / 2.0 + (std::sin(2.0 * theta2) - std::sin(2.0 * theta1)) / 4.0;
  const double uz = (s2 * s2 - s1 * s1) / 2.0;
  sum.m_x += mr * cos_phi;
  sum.m_y += mr * sin_phi;
  sum.m_z += mz;
  // A = a [..] + n_z (s2^2 - s1^2)/2: the same brackets
  const double cosine = std::clamp(a * ur + nz_ * uz, low, high);
  sum.cosine += cosine;
  sum.u_x += ur * cos_phi;
  sum.u_y += ur * sin_phi;
  sum.u_z += uz;
  return cosine;
}

SliceTotals sum_slices(const Vec3& normal, const std::vector<double>& horizon_slopes,
                       SliceQuadrature quadrature) {
  const int directions = static_cast<int>(horizon_slopes.size());
  const double nx = normal[0];
  const double ny = normal[1];
  const double nz = normal[2];
  SliceTotals s;
  for (int k = 0; k < directions; ++k) {
    const double phi = 2.0 * pi * (k + 0.5) / directions;
    const double cos_phi = std::cos(phi);
    const double sin_phi = std::sin(phi);
    const double a = nx * cos_phi + ny * sin_phi;
    const double theta_n = std::atan2(-a, nz);
    const double theta_h = std::atan(horizon_slopes[static_cast<std::size_t>(k)]);  // -inf: -pi/2
    const double theta2 = std::max(theta_n, theta_h);
    if (quadrature == SliceQuadrature::consistent) {
      // 0 <= A_occluded <= A_whole holds exactly; rounding must not break it (as in
      // integrate.cl): then 0 <= sum A <= sum F, and ao = 1 - sum A / sum F is in [0, 1].
      const double whole_a =
          add_slice(s.whole, a, nz, cos_phi, sin_phi, theta_n, pi / 2.0, 0.0, infinity);
      add_slice(s.occluded, a, nz, cos_phi, sin_phi, theta_n, theta2, 0.0, whole_a);
    } else {
      add_slice(s.occluded, a, nz, cos_phi, sin_phi, theta_n, theta2, -infinity, infinity);
    }
    for (std::size_t i = 0; i < 3; ++i) {
      const Vec3& b = rnm_basis()[i];
      const double ab = b[0] * cos_phi + b[1] * sin_phi;
      const double lo = std::max(0.0, std::atan2(-ab, b[2]));
      s.rnm_occluded[i] += lobe_integral(ab, b[2], lo, std::max({lo, theta_n, theta_h}));
      s.rnm_whole[i] += lobe_integral(ab, b[2], lo, pi / 2.0);
    }
  }
  return s;
}

// The maps from the summed slices, D = directions azimuths dphi apart.
TexelMaps combine_slices(const Vec3& normal, const SliceTotals& s, double dphi,
                         SliceQuadrature quadrature) {
  const double nx = normal[0];
  const double ny = normal[1];
  const double nz = normal[2];
  const Sums& occluded = s.occluded;
  const Sums& whole = s.whole;
  // X = X0 - k Q + w (k F - X0), w = (N . Q) / (N . F); subtractive: w = 0.
  auto fraction = [&](double q, double f) {
    return quadrature == SliceQuadrature::consistent && q != 0.0 ? q / f : 0.0;
  };
  auto dot_n = [&](double x, double y, double z) { return nx * x + ny * y + nz * z; };
  const double w_c = fraction(dot_n(occluded.m_x, occluded.m_y, occluded.m_z),
                              dot_n(whole.m_x, whole.m_y, whole.m_z));
  const double w_u = fraction(dot_n(occluded.u_x, occluded.u_y, occluded.u_z),
                              dot_n(whole.u_x, whole.u_y, whole.u_z));
  const double w_ao = fraction(occluded.cosine, whole.cosine);

  TexelMaps maps;
  maps.normal = normal;
  const double c_scale = 3.0 / (2.0 * pi) * dphi;
  auto combine = [](double x0, double k, double q, double f, double w) {
    return x0 - k * q + w * (k * f - x0);
  };
  maps.shadowed_normal = {combine(nx, c_scale, occluded.m_x, whole.m_x, w_c),
                          combine(ny, c_scale, occluded.m_y, whole.m_y, w_c),
                          combine(nz, c_scale, occluded.m_z, whole.m_z, w_c)};
  // ao: X0 = 1, where the combination is 1 - Q / F in exact arithmetic; that form (the
  // kernels') keeps 0 <= ao <= 1 in floating point given Q <= F, combine's rounding does not
  // (Q one ulp below F can leave -1e-19).
  maps.ao = quadrature == SliceQuadrature::consistent
                ? 1.0 - w_ao
                : combine(1.0, dphi / pi, occluded.cosine, whole.cosine, w_ao);
  maps.bent_cosine = normalized_or(maps.shadowed_normal, normal);
  // rnm: consistent, w = w0 (1 - sum O / sum F) by the same D-point sum; subtractive, the
  // whole lobe exactly: w = w0 (1 - dphi sum O / (pi (1 + b_z) / 2)).
  maps.rnm_classic = rnm_classic(normal);
  for (std::size_t i = 0; i < 3; ++i) {
    const double visible = quadrature == SliceQuadrature::consistent
                               ? 1.0 - fraction(s.rnm_occluded[i], s.rnm_whole[i])
                               : 1.0 - dphi * s.rnm_occluded[i] / rnm_lobe_integral();
    maps.rnm[i] = maps.rnm_classic[i] * std::clamp(visible, 0.0, 1.0);
  }
  maps.bent_uniform = normalized_or({combine(pi * nx, dphi, occluded.u_x, whole.u_x, w_u),
                                     combine(pi * ny, dphi, occluded.u_y, whole.u_y, w_u),
                                     combine(pi * nz, dphi, occluded.u_z, whole.u_z, w_u)},
                                    normal);
  return maps;
}

}  // namespace

double occluded_cosine(const Vec3& n, double slope, double phi) {
  const double a = n[0] * std::cos(phi) + n[1] * std::sin(phi);
  const double theta1 = std::atan2(-a, n[2]);
  const double theta2 = std::max(theta1, std::atan(slope));  // -inf slope: -pi/2
  const double s1 = std::sin(theta1), s2 = std::sin(theta2);
  return a * ((theta2 - theta1) / 2 + (std::sin(2 * theta2) - std::sin(2 * theta1)) / 4) +
         n[2] * (s2 * s2 - s1 * s1) / 2;
}

const std::array<Vec3, 3>& rnm_basis() {
  return kRnmBasis;  // rnm_basis.hpp
}

Vec3 rnm_classic(const Vec3& normal) {
  Vec3 w{};
  for (int i = 0; i < 3; ++i) {
    const Vec3& b = rnm_basis()[static_cast<std::size_t>(i)];
    w[static_cast<std::size_t>(i)] =
        std::max(0.0, normal[0] * b[0] + normal[1] * b[1] + normal[2] * b[2]);
  }
  return w;
}

double rnm_lobe_integral() {
  return pi * (1.0 + 1.0 / std::sqrt(3.0)) / 2.0;
}

TexelMaps integrate_slices(const Vec3& normal, const std::vector<double>& horizon_slopes,
                           SliceQuadrature quadrature) {
  if (horizon_slopes.empty()) throw Error(ErrorCode::internal, "reference: no horizon slopes");
  const int directions = static_cast<int>(horizon_slopes.size());
  const double dphi = 2.0 * pi / directions;
  return combine_slices(normal, sum_slices(normal, horizon_slopes, quadrature), dphi, quadrature);
}

Vec3 scene_fit(const Vec3& normal, const Vec3& c_seed, const std::vector<double>& horizon_slopes,
               const SceneProjection& projection) {
  const int directions = static_cast<int>(horizon_slopes.size());
  if (projection.bands.size() != horizon_slopes.size())
    throw Error(ErrorCode::internal, "reference: scene bands for another number of directions");
  const double nx = normal[0], ny = normal[1], nz = normal[2];
  Vec3 o{0.0, 0.0, 0.0};
  for (int k = 0; k < directions; ++k) {
    const double phi = 2.0 * pi * (k + 0.5) / directions;
    const double cos_phi = std::cos(phi), sin_phi = std::sin(phi);
    const double a = nx * cos_phi + ny * sin_phi;
    const double theta_n = std::atan2(-a, nz);
    const double theta2 = std::max(theta_n, std::atan(horizon_slopes[static_cast<std::size_t>(k)]));
    for (const SceneBand& band : projection.bands[static_cast<std::size_t>(k)]) {
      const double t1 = std::max(theta_n, band.elevation0);
      const double t2 = std::min(theta2, band.elevation1);
      if (!(t2 > t1)) continue;
      // int (a cos + n_z sin) (cos cos phi, cos sin phi, sin) cos over [t1, t2].
      const double s1 = std::sin(t1), c1 = std::cos(t1), s2 = std::sin(t2), c2 = std::cos(t2);
      const double cos3 = (s2 - s2 * s2 * s2 / 3.0) - (s1 - s1 * s1 * s1 / 3.0);
      const double sin_cos2 = (c1 * c1 * c1 - c2 * c2 * c2) / 3.0;
      const double sin2_cos = (s2 * s2 * s2 - s1 * s1 * s1) / 3.0;
      const double mr = a * cos3 + nz * sin_cos2;
      o[0] += band.weight * mr * cos_phi;
      o[1] += band.weight * mr * sin_phi;
      o[2] += band.weight * (a * sin_cos2 + nz * sin2_cos);
    }
  }
  const Vec3 d = {nx - c_seed[0], ny - c_seed[1], nz - c_seed[2]};
  Vec3 c{};
  for (int i = 0; i < 3; ++i) {
    double v = normal[static_cast<std::size_t>(i)];
    for (int j = 0; j < 3; ++j) {
      const auto ij = static_cast<std::size_t>(3 * i + j);
      v -= projection.a[ij] * d[static_cast<std::size_t>(j)] +
           projection.c[ij] * o[static_cast<std::size_t>(j)];
    }
    c[static_cast<std::size_t>(i)] = v;
  }
  return c;
}

}  // namespace hbake::reference
