// An independent statement of METHOD 9's scene-aware shadowed normal, for tests. The light
// weight w(L) is read from a spec's "scene" JSON by its own rules (degrees, no bake/scene.hpp),
// and the fit is done by brute force per texel: visibility by ray casting
// (monte_carlo::ray_blocked, exact ray vs bilinear surface, no horizon walk), the elevation
// integrals by Gauss-Legendre, the azimuth integral by the midpoint rule, the 3x3 normal
// equations solved directly.
//
// The fit (METHOD 9, with the seed's own projection for the weight outside every range):
//   w(L) = max(base, weights of the directional ranges containing L), base = max(epsilon, sky)
//   M = base (2 pi / 3) I + int (w - base) L L^T dL                 (upper hemisphere z > 0)
//   b = base (2 pi / 3) c_seed + int (w - base) F~(L) L dL
//   F~(L) = L.N where L.N <= 0 (linear continuation below the tangent plane), V(L) L.N above
//   c = M^-1 b,   c_seed = (3 / 2 pi) int_{L.N > 0} V(L) (L.N) L dL   (METHOD 1, eq. 1)
// Fixed lights (one elevation and one azimuth) are not part of the fit.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "bake/monte_carlo.hpp"
#include "bake/reference.hpp"

namespace hbake::test {

using Vec3 = reference::Vec3;
using Mat3 = std::array<double, 9>;  // row-major

constexpr double kPi = std::numbers::pi;
constexpr double kRad = kPi / 180.0;

// --- the scene's weight function, in degrees -------------------------------------------------

struct OracleRange {
  double e0 = 0, e1 = 90;  // elevation, degrees
  bool full = true;        // every azimuth
  double a0 = 0;           // degrees in [0, 360): counter-clockwise from a0 over span
  double span = 360;       // degrees, (0, 360) unless full
  double weight = 1;

  bool contains(double elevation, double azimuth) const {
    if (elevation < e0 || elevation > e1) return false;
    if (full) return true;
    const double from = std::fmod(std::fmod(azimuth - a0, 360.0) + 360.0, 360.0);
    return from <= span;
  }
};

struct OracleScene {
  std::vector<OracleRange> ranges;  // directional ranges only
  double epsilon = 0.01;
  std::optional<double> sky;

  double base() const { return sky ? std::max(epsilon, *sky) : epsilon; }
  double weight(double elevation, double azimuth) const {
    double w = base();
    for (const auto& r : ranges)
      if (r.contains(elevation, azimuth)) w = std::max(w, r.weight);
    return w;
  }
  // Every azimuth edge of a range, degrees in [0, 360), with 0 and 360, sorted.
  std::vector<double> azimuth_cuts() const {
    std::vector<double> cuts = {0.0, 360.0};
    for (const auto& r : ranges)
      if (!r.full) {
        cuts.push_back(r.a0);
        cuts.push_back(std::fmod(r.a0 + r.span, 360.0));
      }
    std::sort(cuts.begin(), cuts.end());
    cuts.erase(std::unique(cuts.begin(), cuts.end()), cuts.end());
    return cuts;
  }
  // Every elevation edge of a range, with 0 and 90, sorted.
  std::vector<double> elevation_levels() const {
    std::vector<double> levels = {0.0, 90.0};
    for (const auto& r : ranges) {
      levels.push_back(r.e0);
      levels.push_back(r.e1);
    }
    std::sort(levels.begin(), levels.end());
    levels.erase(std::unique(levels.begin(), levels.end()), levels.end());
    return levels;
  }
};

inline double wrap360(double a) {
  return std::fmod(std::fmod(a, 360.0) + 360.0, 360.0);
}

// The spec's "scene" object as the METHOD reads it (assumes it is valid).
inline OracleScene oracle_scene(const nlohmann::json& scene) {
  OracleScene s;
  if (scene.contains("epsilon")) s.epsilon = scene["epsilon"].get<double>();
  for (const auto& l : scene["lights"]) {
    if (l["type"] == "sky") {
      s.sky = l.contains("weight") ? l["weight"].get<double>() : 1.0;
      continue;
    }
    OracleRange r;
    const auto& e = l["elevation"];
    r.e0 = e.is_number() ? e.get<double>() : e[0].get<double>();
    r.e1 = e.is_number() ? e.get<double>() : e[1].get<double>();
    if (l.contains("azimuth")) {
      const auto& a = l["azimuth"];
      const double a0 = a.is_number() ? a.get<double>() : a[0].get<double>();
      const double a1 = a.is_number() ? a.get<double>() : a[1].get<double>();
      const double span = a1 >= a0 ? a1 - a0 : a1 - a0 + 360.0;
      r.full = span >= 360.0;
      r.a0 = r.full ? 0.0 : wrap360(a0);
      r.span = r.full ? 360.0 : span;
    }
    if (l.contains("weight")) r.weight = l["weight"].get<double>();
    const bool fixed = r.e0 == r.e1 && !r.full && r.span == 0.0;
    if (!fixed) s.ranges.push_back(r);
  }
  return s;
}

// --- quadrature -------------------------------------------------------------------------------

// Gauss-Legendre nodes and weights on [-1, 1] (Newton on P_n): exact for polynomials of degree
// 2n - 1; the integrands here are trigonometric polynomials of degree <= 3 in theta on intervals
// of at most pi / 2, where 12 nodes are accurate to ~1e-16.
struct GaussLegendre {
  std::vector<double> x, w;
  explicit GaussLegendre(int n) : x(n), w(n) {
    for (int i = 0; i < n; ++i) {
      double z = std::cos(kPi * (i + 0.75) / (n + 0.5)), dp = 0;
      for (int it = 0; it < 100; ++it) {
        double p0 = 1, p1 = z;
        for (int k = 2; k <= n; ++k) {
          const double p2 = ((2 * k - 1) * z * p1 - (k - 1) * p0) / k;
          p0 = p1;
          p1 = p2;
        }
        dp = n * (z * p1 - p0) / (z * z - 1);
        const double dz = p1 / dp;
        z -= dz;
        if (std::abs(dz) < 1e-16) break;
      }
      x[i] = z;
      w[i] = 2 / ((1 - z * z) * dp * dp);
    }
  }
  // sum of f(t) dt over [a, b]
  template <class F>
  void over(double a, double b, F&& f) const {
    if (!(b > a)) return;
    const double h = 0.5 * (b - a), m = 0.5 * (a + b);
    for (std::size_t i = 0; i < x.size(); ++i) f(m + h * x[i], h * w[i]);
  }
};

inline const GaussLegendre& gauss12() {
  static const GaussLegendre g(12);
  return g;
}

inline Vec3 direction(double theta, double phi) {
  return {std::cos(theta) * std::cos(phi), std::cos(theta) * std::sin(phi), std::sin(theta)};
}

inline double dot(const Vec3& a, const Vec3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

// Solves M x = b for a symmetric positive definite M (Cholesky); false when it is not.
inline bool solve_spd(const Mat3& m, const Vec3& b, Vec3& x) {
  double l[3][3] = {};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j <= i; ++j) {
      double s = m[3 * i + j];
      for (int k = 0; k < j; ++k) s -= l[i][k] * l[j][k];
      if (i == j) {
        if (!(s > 0)) return false;
        l[i][i] = std::sqrt(s);
      } else {
        l[i][j] = s / l[j][j];
      }
    }
  double y[3];
  for (int i = 0; i < 3; ++i) {
    double s = b[i];
    for (int k = 0; k < i; ++k) s -= l[i][k] * y[k];
    y[i] = s / l[i][i];
  }
  for (int i = 2; i >= 0; --i) {
    double s = y[i];
    for (int k = i + 1; k < 3; ++k) s -= l[k][i] * x[k];
    x[i] = s / l[i][i];
  }
  return true;
}

// int over phi in [phi_lo, phi_hi] (degrees) and the whole upper hemisphere of (w - base) g(L),
// g given the direction and its quadrature weight (solid angle, cos(theta) included): every cell
// between the scene's azimuth cuts and elevation levels has one weight, read at its middle;
// 12 x 12 Gauss-Legendre nodes per piece of a cell.
template <class G>
void for_each_extra_node(const OracleScene& s, double phi_lo, double phi_hi, G&& g) {
  std::vector<double> cuts = {phi_lo, phi_hi};
  for (double c : s.azimuth_cuts())
    if (c > phi_lo && c < phi_hi) cuts.push_back(c);
  std::sort(cuts.begin(), cuts.end());
  const auto levels = s.elevation_levels();
  const auto& gl = gauss12();
  for (std::size_t i = 0; i + 1 < cuts.size(); ++i)
    for (std::size_t j = 0; j + 1 < levels.size(); ++j) {
      const double extra =
          s.weight(0.5 * (levels[j] + levels[j + 1]), 0.5 * (cuts[i] + cuts[i + 1])) - s.base();
      if (!(extra > 0)) continue;
      // Pieces of at most 30 degrees a side keep 12 nodes exact to rounding.
      const int np = static_cast<int>(std::ceil((cuts[i + 1] - cuts[i]) / 30.0));
      const int nt = static_cast<int>(std::ceil((levels[j + 1] - levels[j]) / 30.0));
      for (int a = 0; a < np; ++a)
        for (int b = 0; b < nt; ++b) {
          const double p0 = cuts[i] + (cuts[i + 1] - cuts[i]) * a / np;
          const double p1 = cuts[i] + (cuts[i + 1] - cuts[i]) * (a + 1) / np;
          const double t0 = levels[j] + (levels[j + 1] - levels[j]) * b / nt;
          const double t1 = levels[j] + (levels[j + 1] - levels[j]) * (b + 1) / nt;
          gl.over(p0 * kRad, p1 * kRad, [&](double phi, double wp) {
            gl.over(t0 * kRad, t1 * kRad, [&](double theta, double wt) {
              g(direction(theta, phi), extra * wp * wt * std::cos(theta));
            });
          });
        }
    }
}

// M = base (2 pi / 3) I + int (w - base) L L^T dL, by quadrature.
inline Mat3 oracle_m(const OracleScene& s) {
  Mat3 m{};
  for (int i = 0; i < 3; ++i) m[4 * i] = s.base() * 2 * kPi / 3;
  for_each_extra_node(s, 0.0, 360.0, [&](const Vec3& l, double dw) {
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) m[3 * i + j] += dw * l[i] * l[j];
  });
  return m;
}

// int over phi in [phi_lo, phi_hi] (degrees) and the hemisphere of (w - base) dL.
inline double oracle_extra_solid_angle(const OracleScene& s, double phi_lo, double phi_hi) {
  double a = 0;
  for_each_extra_node(s, phi_lo, phi_hi, [&](const Vec3&, double dw) { a += dw; });
  return a;
}

// --- the brute-force fit at one texel ---------------------------------------------------------

struct BruteFit {
  Vec3 normal{};
  Vec3 seed{};  // c_seed, METHOD eq. 1
  Vec3 c{};     // the scene's fit
  Mat3 m{};
  int rays = 0;
  // Directions whose visibility contradicts "visible iff elevation > the horizon" (METHOD 3).
  int monotonicity_violations = 0;
};

// `azimuths` midpoint cells of 360 / azimuths degrees; every azimuth edge of the scene's ranges
// must fall on a cell edge (so a cell is wholly inside or outside each range).
inline BruteFit brute_force_fit(const HeightField& field, const reference::Options& options,
                                int col, int row, const OracleScene& scene, int azimuths = 720) {
  BruteFit fit;
  const double step = 360.0 / azimuths;
  for (double cut : scene.azimuth_cuts()) {
    const double k = cut / step;
    EXPECT_NEAR(k, std::round(k), 1e-9) << "azimuth edge " << cut << " is not on the grid";
  }
  const Vec3 n = reference::normal_at(field, options, col, row);
  fit.normal = n;
  const double base = scene.base();
  const auto levels = scene.elevation_levels();
  const auto& gl = gauss12();
  const double dphi = 2 * kPi / azimuths;
  Vec3 seed{}, b{};
  Mat3 m{};
  for (int j = 0; j < azimuths; ++j) {
    const double phi = dphi * (j + 0.5);
    auto blocked = [&](double theta) {
      ++fit.rays;
      return monte_carlo::ray_blocked(field, options, col, row, direction(theta, phi));
    };
    // The tangent plane of N crosses this azimuth at theta_N; above it the visible set is
    // (theta_vis, pi/2], found by bisection on the ray caster.
    const double a = n[0] * std::cos(phi) + n[1] * std::sin(phi);
    const double theta_n = std::atan2(-a, n[2]);
    double lo = theta_n, hi = kPi / 2;
    if (blocked(theta_n + 1e-12)) {
      for (int it = 0; it < 26; ++it) {
        const double mid = 0.5 * (lo + hi);
        (blocked(mid) ? lo : hi) = mid;
      }
    } else {
      hi = theta_n;
    }
    const double theta_vis = hi;
    for (double q : {0.5}) {
      if (blocked(theta_vis + q * (kPi / 2 - theta_vis))) ++fit.monotonicity_violations;
      if (theta_vis - theta_n > 1e-6 && !blocked(theta_n + q * (theta_vis - theta_n)))
        ++fit.monotonicity_violations;
    }
    // Seed: int_{theta_vis}^{pi/2} (L.N) L cos(theta) dtheta.
    gl.over(theta_vis, kPi / 2, [&](double t, double wt) {
      const Vec3 l = direction(t, phi);
      const double f = dot(l, n) * wt * std::cos(t) * dphi;
      for (int i = 0; i < 3; ++i) seed[i] += f * l[i];
    });
    // Ranges: each elevation band between the levels has one weight in this cell; F~ = L.N
    // except on (theta_N, theta_vis), where the direction is above the tangent plane and blocked.
    const double phi_deg = (j + 0.5) * step;
    for (std::size_t k = 0; k + 1 < levels.size(); ++k) {
      const double extra = scene.weight(0.5 * (levels[k] + levels[k + 1]), phi_deg) - base;
      if (!(extra > 0)) continue;
      std::vector<double> edges = {levels[k] * kRad, levels[k + 1] * kRad};
      for (double e : {theta_n, theta_vis})
        if (e > edges.front() && e < edges.back()) edges.insert(edges.end() - 1, e);
      std::sort(edges.begin(), edges.end());
      for (std::size_t p = 0; p + 1 < edges.size(); ++p) {
        const double mid = 0.5 * (edges[p] + edges[p + 1]);
        const bool dark = mid > theta_n && mid < theta_vis;
        gl.over(edges[p], edges[p + 1], [&](double t, double wt) {
          const Vec3 l = direction(t, phi);
          const double dw = extra * wt * std::cos(t) * dphi;
          const double f = dark ? 0.0 : dot(l, n);
          for (int r = 0; r < 3; ++r) {
            b[r] += dw * f * l[r];
            for (int s = 0; s < 3; ++s) m[3 * r + s] += dw * l[r] * l[s];
          }
        });
      }
    }
  }
  for (int i = 0; i < 3; ++i) fit.seed[i] = 3 / (2 * kPi) * seed[i];
  const double k0 = base * 2 * kPi / 3;
  for (int i = 0; i < 3; ++i) {
    m[4 * i] += k0;
    b[i] += k0 * fit.seed[i];
  }
  fit.m = m;
  EXPECT_TRUE(solve_spd(m, b, fit.c)) << "M is not positive definite";
  return fit;
}

}  // namespace hbake::test
