#include "bake/reference.hpp"

#include "bake/rnm_basis.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>
#include <thread>

#include "common/error.hpp"

namespace hbake::reference {

namespace {

constexpr double pi = std::numbers::pi;
constexpr double infinity = std::numeric_limits<double>::infinity();

// Index along an axis with the border rule: wrap modulo the size (negative too), clamp to the
// edge. The clamp walk never leaves [0,W-1]x[0,H-1]; clamping only serves cells whose far side
// lies outside while the ray runs exactly along the border line (their weight there is zero).
long long border_index(long long index, int size, Borders borders) {
  if (index >= 0 && index < size) return index;  // the common case: no division
  if (borders == Borders::clamp) return index < 0 ? 0 : size - 1;
  index %= size;
  return index < 0 ? index + size : index;
}

void check_field(const HeightField& field) {
  if (field.width <= 0 || field.height <= 0 ||
      field.values.size() !=
          static_cast<std::size_t>(field.width) * static_cast<std::size_t>(field.height)) {
    throw Error(ErrorCode::internal, "reference: height field size does not match its samples");
  }
}

// The four samples of cell (i,j) = [i,i+1] x [j,j+1] in (column,row) coordinates.
struct Cell {
  double h00, h10, h01, h11;  // h<du><dv>: (i,j), (i+1,j), (i,j+1), (i+1,j+1)

  Cell(const PreparedMap& map, long long i, long long j) {
    const Borders borders = map.options().borders;
    const long long c0 = border_index(i, map.width(), borders);
    const long long c1 = border_index(c0 + 1, map.width(), borders);
    const long long r0 = border_index(j, map.height(), borders);
    const long long r1 = border_index(r0 + 1, map.height(), borders);
    h00 = map.at(c0, r0);
    h10 = map.at(c1, r0);
    h01 = map.at(c0, r1);
    h11 = map.at(c1, r1);
  }

  // Lerp form (std::lerp): exact at the corners, so a sample seen exactly at a corner keeps its
  // value, and exact for equal ends, so a cell of four equal heights is constant (a weighted
  // sum (1 - u) a + u a is not: 1e12 at depth 1e-6 gave horizons of 1.4e-9 on a constant map).
  double value(double fu, double fv) const {
    fu = std::clamp(fu, 0.0, 1.0);
    fv = std::clamp(fv, 0.0, 1.0);
    return std::lerp(std::lerp(h00, h01, fv), std::lerp(h10, h11, fv), fu);
  }
};

double direction_component(double v) {
  // cos(pi/2) is 6e-17, not 0: snap so that axis-aligned rays run exactly along a row or column.
  return std::abs(v) < 1e-15 ? 0.0 : v;
}

// An infinite max_distance means unlimited (the wrap walk then needs its cap to end).
bool limited_range(const Options& options) {
  return options.max_distance && std::isfinite(*options.max_distance);
}

double walk_horizon(const PreparedMap& map, int col, int row, double phi, double* where = nullptr) {
  const Options& options = map.options();
  const double du = direction_component(std::cos(phi));   // columns per unit t
  const double dv = direction_component(-std::sin(phi));  // rows per unit t
  const double h0 = map.at(col, row);

  double best = -infinity;
  double best_t = 0.0;  // where the best slope was found (0: the start value or the tangent at p)
  auto raise = [&](double slope, double t) {
    if (slope > best) {
      best = slope;
      best_t = t;
    }
  };
  double t_end = infinity;
  if (limited_range(options)) {
    t_end = *options.max_distance;
  } else if (options.borders == Borders::wrap) {
    best = 0.0;  // METHOD 3: with wrap and unlimited range, theta_h >= 0
    t_end = 64.0 * std::max(map.width(), map.height());  // safety cap; the early exit ends sooner
  }
  if (options.borders == Borders::clamp) {
    // The surface ends at the border sample lines.
    if (du > 0) t_end = std::min(t_end, (map.width() - 1 - col) / du);
    if (du < 0) t_end = std::min(t_end, col / -du);
    if (dv > 0) t_end = std::min(t_end, (map.height() - 1 - row) / dv);
    if (dv < 0) t_end = std::min(t_end, row / -dv);
  }
  if (!(t_end > 0.0)) {  // no sample (clamp pointing out at the border, or R <= 0)
    if (where) *where = 0.0;
    return best;
  }

  // The ray starts at a cell corner; the first cell is the one in the direction of travel.
  long long i = du < 0 ? col - 1 : col;
  long long j = dv < 0 ? row - 1 : row;
  const int step_i = du < 0 ? -1 : 1;
  const int step_j = dv < 0 ? -1 : 1;
  // Crossing n of the column (row) lines is at t = n / |du|; counting avoids accumulated error.
  long long crossings_u = 1;
  long long crossings_v = 1;
  auto next_u = [&] { return du != 0 ? crossings_u / std::abs(du) : infinity; };
  auto next_v = [&] { return dv != 0 ? crossings_v / std::abs(dv) : infinity; };

  double t_a = 0.0;
  while (t_a < t_end) {
    // Exact early exit (METHOD 3): nothing at t >= t_a rises above (H_max - H0) / t_a.
    if (t_a > 0.0 && (map.highest() - h0) / t_a <= best) break;

    const double t_u = next_u();
    const double t_v = next_v();
    const double t_b = std::min({t_u, t_v, t_end});
    const Cell cell(map, i, j);
    // Origin relative to the cell corner: the fractions along the ray are a + t d.
    const double a_u = static_cast<double>(col - i);
    const double a_v = static_cast<double>(row - j);
    auto height_at = [&](double t) { return cell.value(a_u + t * du, a_v + t * dv); };

    // Cheap exact skip: (top - H0)/t is monotone in t, so if it is <= best at both ends no point
    // of this cell can rise above the horizon found so far.
    const double top = std::max({cell.h00, cell.h10, cell.h01, cell.h11});
    const bool can_rise = t_a == 0.0 || (top - h0) / t_a > best || (top - h0) / t_b > best;
    if (can_rise) {
      raise((height_at(t_b) - h0) / t_b, t_b);

      // Along the ray the bilinear patch is q(t) = A t^2 + B t + C.
      const double e_u = cell.h10 - cell.h00;
      const double e_v = cell.h01 - cell.h00;
      const double k = cell.h00 - cell.h10 - cell.h01 + cell.h11;
      const double quad_a = k * du * dv;
      if (t_a == 0.0) {
        // First cell: q(0) = H0 (the start is its corner), so (q - H0)/t = A t + B is linear and
        // its supremum on (0, t_b] is the larger end: the limit B at 0+ (the directional
        // derivative) or the value at t_b, taken above.
        const double quad_b = e_u * du + e_v * dv + k * (a_u * dv + a_v * du);
        raise(quad_b, 0.0);
      } else if (quad_a != 0.0) {
        // d/dt (q - H0)/t = 0  <=>  A t^2 = C - H0: the only interior candidate.
        const double quad_c = cell.h00 + e_u * a_u + e_v * a_v + k * a_u * a_v;
        const double ratio = (quad_c - h0) / quad_a;
        if (ratio > 0.0) {
          const double t_star = std::sqrt(ratio);
          if (t_star > t_a && t_star < t_b) {
            raise((height_at(t_star) - h0) / t_star, t_star);
          }
        }
      }
    }

    if (t_b >= t_end) break;
    if (t_u <= t_b) {
      i += step_i;
      ++crossings_u;
    }
    if (t_v <= t_b) {  // both at once: the ray passes exactly through a corner
      j += step_j;
      ++crossings_v;
    }
    t_a = t_b;
  }
  if (where) *where = best_t;
  return best;
}

Vec3 central_normal(const PreparedMap& map, int col, int row) {
  // Central differences; clamp: one-sided at the border (divided by the actual distance).
  auto difference = [&](int index, int size, auto height_at) {
    if (map.options().borders == Borders::wrap) {
      return (height_at(index + 1) - height_at(index - 1)) / 2.0;
    }
    if (size == 1) return 0.0;
    const int lo = std::max(index - 1, 0);
    const int hi = std::min(index + 1, size - 1);
    return (height_at(hi) - height_at(lo)) / (hi - lo);
  };
  const double dh_dcol = difference(col, map.width(), [&](int c) { return map.at(c, row); });
  const double dh_drow = difference(row, map.height(), [&](int r) { return map.at(col, r); });
  // +y is up the image: dH/dy = -dH/drow.
  const double nx = -dh_dcol;
  const double ny = dh_drow;
  const double length = std::sqrt(nx * nx + ny * ny + 1.0);
  return {nx / length, ny / length, 1.0 / length};
}

Vec3 normalized_or(const Vec3& v, const Vec3& fallback) {
  const double length = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (!(length > 0.0)) return fallback;  // fully occluded: no direction to report
  return {v[0] / length, v[1] / length, v[2] / length};
}

void check_texel(const PreparedMap& map, int col, int row) {
  if (col < 0 || col >= map.width() || row < 0 || row >= map.height()) {
    throw Error(ErrorCode::internal, "reference: texel outside the map");
  }
}

void check_options(const Options& options) {
  if (!std::isfinite(options.depth)) {
    throw Error(ErrorCode::invalid_spec, "reference: depth must be finite", "depth");
  }
  if (options.max_distance && std::isnan(*options.max_distance)) {
    throw Error(ErrorCode::invalid_spec, "reference: max_distance is NaN", "max_distance");
  }
}

void check_directions(const Options& options) {
  if (options.directions <= 0) {
    throw Error(ErrorCode::invalid_spec, "reference: directions must be > 0", "directions");
  }
}

}  // namespace

double PreparedMap::at(long long col, long long row) const {
  col = border_index(col, width_, options_.borders);
  row = border_index(row, height_, options_.borders);
  return heights_[static_cast<std::size_t>(row * width_ + col)];
}

std::vector<double> texel_heights(const HeightField& field, double depth) {
  check_field(field);
  std::vector<double> heights(field.values.size());
  const double scale = depth * field.width;
  for (std::size_t i = 0; i < heights.size(); ++i) {
    // METHOD 8: NaN/Inf input is rejected, never propagated.
    if (!std::isfinite(field.values[i])) {
      throw Error(ErrorCode::non_finite, "reference: NaN or Inf in the height data");
    }
    heights[i] = static_cast<double>(field.values[i]) * scale;
  }
  return heights;
}

PreparedMap::PreparedMap(const HeightField& field, const Options& options)
    : options_(options),
      width_(field.width),
      height_(field.height),
      heights_(texel_heights(field, options.depth)),
      highest_(*std::max_element(heights_.begin(), heights_.end())) {
  check_options(options);
}

Vec3 normal_at(const PreparedMap& map, int col, int row) {
  check_texel(map, col, row);
  return central_normal(map, col, row);
}

double horizon_slope(const PreparedMap& map, int col, int row, double phi) {
  check_texel(map, col, row);
  return walk_horizon(map, col, row, phi);
}

HorizonPoint horizon_point(const PreparedMap& map, int col, int row, double phi) {
  check_texel(map, col, row);
  HorizonPoint h;
  h.slope = walk_horizon(map, col, row, phi, &h.distance);
  return h;
}

double occluded_cosine(const Vec3& n, double slope, double phi) {
  const double a = n[0] * std::cos(phi) + n[1] * std::sin(phi);
  const double theta1 = std::atan2(-a, n[2]);
  const double theta2 = std::max(theta1, std::atan(slope));  // -inf slope: -pi/2
  const double s1 = std::sin(theta1), s2 = std::sin(theta2);
  return a * ((theta2 - theta1) / 2 + (std::sin(2 * theta2) - std::sin(2 * theta1)) / 4) +
         n[2] * (s2 * s2 - s1 * s1) / 2;
}

void add_bounces(const PreparedMap& map, int bounces, const std::vector<double>& albedo,
                 std::vector<Vec3>& c, std::vector<double>* ao) {
  const int w = map.width(), h = map.height(), d = map.options().directions;
  const std::size_t texels = static_cast<std::size_t>(w) * h;
  if (c.size() != texels || (ao && ao->size() != texels) ||
      (albedo.size() != 1 && albedo.size() != texels) || d < 1)
    throw Error(ErrorCode::internal, "reference::add_bounces: inconsistent sizes");
  const bool wrap = map.options().borders == Borders::wrap;
  // Bilinear at texel coordinates (x, y) of a per-texel quantity, with the border rule.
  auto sample = [&](auto value, double x, double y) {
    const double fx = std::floor(x), fy = std::floor(y);
    const double wx = x - fx, wy = y - fy;
    auto at = [&](long long col, long long row) {
      col = wrap ? ((col % w) + w) % w : std::clamp<long long>(col, 0, w - 1);
      row = wrap ? ((row % h) + h) % h : std::clamp<long long>(row, 0, h - 1);
      return value(static_cast<std::size_t>(row) * w + static_cast<std::size_t>(col));
    };
    const auto i = static_cast<long long>(fx), j = static_cast<long long>(fy);
    const auto top = at(i, j) * (1 - wx) + at(i + 1, j) * wx;
    const auto bottom = at(i, j + 1) * (1 - wx) + at(i + 1, j + 1) * wx;
    return top * (1 - wy) + bottom * wy;
  };
  auto rho = [&](double x, double y) {
    return albedo.size() == 1 ? albedo[0] : sample([&](std::size_t i) { return albedo[i]; }, x, y);
  };
  // The distance at which the ray from (col, row) toward phi at slope `target` first meets the
  // surface, searched up to `limit` (steps of 1/8 texel, growing slowly far out; the crossing
  // interpolated linearly between samples); `fallback` when it does not within the limit.
  auto first_reach = [&](int col, int row, double phi, double target, double limit,
                         double fallback) {
    const double du = direction_component(std::cos(phi)), dv = direction_component(-std::sin(phi));
    const double h0 = map.at(col, row);
    auto height = [&](double x, double y) {
      const double fx = std::floor(x), fy = std::floor(y);
      const auto i = static_cast<long long>(fx), j = static_cast<long long>(fy);
      const double wx = x - fx, wy = y - fy;
      return (map.at(i, j) * (1 - wx) + map.at(i + 1, j) * wx) * (1 - wy) +
             (map.at(i, j + 1) * (1 - wx) + map.at(i + 1, j + 1) * wx) * wy;
    };
    double t_prev = 0.0, f_prev = 0.0;  // f = H - h0 - target t, 0 at p
    for (double t = 0.125; t <= limit + 1e-9; t += 0.125 + t / 128) {
      const double x = col + t * du, y = row + t * dv;
      if (!wrap && (x < -1e-9 || x > w - 1 + 1e-9 || y < -1e-9 || y > h - 1 + 1e-9)) break;
      const double f = height(x, y) - h0 - target * t;
      if (f >= 0.0) return f_prev < 0.0 ? t_prev + (t - t_prev) * f_prev / (f_prev - f) : t_prev;
      t_prev = t;
      f_prev = f;
    }
    return fallback;
  };
  // The front half's cosine-weighted solid angle of one slice, [theta_N, pi/2] (the consistent
  // quadrature's denominator, as the ao of integrate_slices).
  auto front = [](const Vec3& n, double phi) {
    const double a = n[0] * std::cos(phi) + n[1] * std::sin(phi);
    const double theta1 = std::atan2(-a, n[2]);
    const double s1 = std::sin(theta1);
    return std::max(0.0, a * ((std::numbers::pi / 2 - theta1) / 2 - std::sin(2 * theta1) / 4) +
                             n[2] * (1 - s1 * s1) / 2);
  };
  const double cap = 64.0 * std::max(w, h);
  // Each bounce walks every texel's D horizons again (A_k and q_k, the same each time) rather
  // than keep D points per texel; rows are shared by the hardware threads.
  const double dphi = 2.0 * std::numbers::pi / d;
  const std::vector<Vec3> c0 = c;
  const std::vector<double> ao0 = ao ? *ao : std::vector<double>{};
  for (int b = 0; b < bounces; ++b) {
    const std::vector<Vec3> prev = c;
    const std::vector<double> prev_ao = ao ? *ao : std::vector<double>{};
    std::atomic<int> next_row{0};
    auto worker = [&] {
      for (int row; (row = next_row.fetch_add(1)) < h;)
        for (int col = 0; col < w; ++col) {
          const std::size_t i = static_cast<std::size_t>(row) * w + col;
          const Vec3 n = normal_at(map, col, row);
          Vec3 sum{0, 0, 0};
          double sum_ao = 0.0, whole = 0.0;
          for (int k = 0; k < d; ++k) {
            const double phi = dphi * (k + 0.5);
            double t_h = 0.0;
            const double slope = walk_horizon(map, col, row, phi, &t_h);
            whole += front(n, phi);
            const double a = occluded_cosine(n, slope, phi);
            if (!(a > 0.0)) continue;
            // The middle direction of the occluded interval, and the point it meets.
            const double ca = n[0] * std::cos(phi) + n[1] * std::sin(phi);
            const double theta1 = std::atan2(-ca, n[2]);
            const double theta_m = 0.5 * (theta1 + std::max(theta1, std::atan(slope)));
            const double t =
                first_reach(col, row, phi, std::tan(theta_m), t_h > 0.0 ? t_h : cap, t_h);
            const double x = col + t * direction_component(std::cos(phi));
            const double y = row - t * direction_component(std::sin(phi));
            const double weight = a * rho(x, y);
            for (int j = 0; j < 3; ++j)
              sum[j] += weight * sample([&](std::size_t q) { return prev[q][j]; }, x, y);
            if (ao) sum_ao += weight * sample([&](std::size_t q) { return prev_ao[q]; }, x, y);
          }
          const double k = whole > 0.0 ? 1.0 / whole : 0.0;
          for (int j = 0; j < 3; ++j) c[i][j] = c0[i][j] + k * sum[j];
          if (ao) (*ao)[i] = ao0[i] + k * sum_ao;
        }
    };
    std::vector<std::jthread> pool;
    for (unsigned t = 0; t < std::max(1u, std::thread::hardware_concurrency()); ++t)
      pool.emplace_back(worker);
  }
}

std::vector<double> horizon_slopes(const PreparedMap& map, int col, int row) {
  check_texel(map, col, row);
  check_directions(map.options());
  const int directions = map.options().directions;
  std::vector<double> slopes(static_cast<std::size_t>(directions));
  for (int k = 0; k < directions; ++k) {
    const double phi = 2.0 * pi * (k + 0.5) / directions;
    slopes[static_cast<std::size_t>(k)] = walk_horizon(map, col, row, phi);
  }
  return slopes;
}

TexelMaps bake_texel(const PreparedMap& map, int col, int row) {
  return integrate_slices(normal_at(map, col, row), horizon_slopes(map, col, row),
                          map.options().quadrature);
}

Vec3 normal_at(const HeightField& field, const Options& options, int col, int row) {
  return normal_at(PreparedMap(field, options), col, row);
}

double horizon_slope(const HeightField& field, const Options& options, int col, int row,
                     double phi) {
  return horizon_slope(PreparedMap(field, options), col, row, phi);
}

std::vector<double> horizon_slopes(const HeightField& field, const Options& options, int col,
                                   int row) {
  return horizon_slopes(PreparedMap(field, options), col, row);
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
  const double nx = normal[0];
  const double ny = normal[1];
  const double nz = normal[2];

  // Integrals over theta in [theta1, theta2] of one slice (METHOD 4), summed over the slices:
  // the occluded part, and (for the consistent form) the whole front half [theta_N, pi/2].
  struct Sums {
    double m_x = 0.0, m_y = 0.0, m_z = 0.0;  // integral of (omega . N) omega
    double cosine = 0.0;                     // integral of (omega . N)
    double u_x = 0.0, u_y = 0.0, u_z = 0.0;  // integral of omega
  };
  Sums occluded, whole;
  // rnm: per basis lobe, the integral of (omega . b) cos over the occluded part of
  // [max(0, theta_b), pi/2] (below max(theta_N, theta_h)), and over all of it.
  double rnm_occluded[3] = {0.0, 0.0, 0.0}, rnm_whole[3] = {0.0, 0.0, 0.0};
  auto lobe = [](double a, double bz, double theta1, double theta2) {
    if (!(theta2 > theta1)) return 0.0;
    const double ur =
        (theta2 - theta1) / 2.0 + (std::sin(2.0 * theta2) - std::sin(2.0 * theta1)) / 4.0;
    const double uz =
        (std::sin(theta2) * std::sin(theta2) - std::sin(theta1) * std::sin(theta1)) / 2.0;
    return a * ur + bz * uz;
  };
  // Adds one slice's integrals over [theta1, theta2]; its A is kept in [low, high] and returned.
  auto add = [](Sums& sum, double a, double nz_, double cos_phi, double sin_phi, double theta1,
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
  };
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
      const double whole_a = add(whole, a, nz, cos_phi, sin_phi, theta_n, pi / 2.0, 0.0, infinity);
      add(occluded, a, nz, cos_phi, sin_phi, theta_n, theta2, 0.0, whole_a);
    } else {
      add(occluded, a, nz, cos_phi, sin_phi, theta_n, theta2, -infinity, infinity);
    }
    for (std::size_t i = 0; i < 3; ++i) {
      const Vec3& b = rnm_basis()[i];
      const double ab = b[0] * cos_phi + b[1] * sin_phi;
      const double lo = std::max(0.0, std::atan2(-ab, b[2]));
      rnm_occluded[i] += lobe(ab, b[2], lo, std::max({lo, theta_n, theta_h}));
      rnm_whole[i] += lobe(ab, b[2], lo, pi / 2.0);
    }
  }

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
                               ? 1.0 - fraction(rnm_occluded[i], rnm_whole[i])
                               : 1.0 - dphi * rnm_occluded[i] / rnm_lobe_integral();
    maps.rnm[i] = maps.rnm_classic[i] * std::clamp(visible, 0.0, 1.0);
  }
  maps.bent_uniform = normalized_or({combine(pi * nx, dphi, occluded.u_x, whole.u_x, w_u),
                                     combine(pi * ny, dphi, occluded.u_y, whole.u_y, w_u),
                                     combine(pi * nz, dphi, occluded.u_z, whole.u_z, w_u)},
                                    normal);
  return maps;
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

TexelMaps bake_texel(const HeightField& field, const Options& options, int col, int row) {
  return bake_texel(PreparedMap(field, options), col, row);
}

std::vector<TexelMaps> bake_all(const HeightField& field, const Options& options) {
  check_directions(options);
  const PreparedMap map(field, options);
  std::vector<TexelMaps> maps(field.values.size());
  // Texels are independent: rows are handed out to threads; the result does not depend on it.
  std::atomic<int> next_row{0};
  auto work = [&] {
    for (int row = next_row++; row < field.height; row = next_row++) {
      for (int col = 0; col < field.width; ++col) {
        maps[static_cast<std::size_t>(row) * static_cast<std::size_t>(field.width) +
             static_cast<std::size_t>(col)] = bake_texel(map, col, row);
      }
    }
  };
  const unsigned threads = std::clamp(std::thread::hardware_concurrency(), 1u, 64u);
  {
    std::vector<std::jthread> pool;
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
  }
  return maps;
}

}  // namespace hbake::reference
