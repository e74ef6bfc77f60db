// The reference's surface: the map's heights with the border rule, the normals, the exact
// horizons (the walk over the bilinear cells), and what walks them for every texel (the bounces
// of METHOD 7, bake_texel, bake_all). The closed-form slice integration is in
// reference_slices.cpp.
#include "bake/reference.hpp"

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

// A walk's ray from texel (col, row), a cell corner at height h0: (du, dv) columns and rows per
// unit t.
struct Ray {
  int col, row;
  double du, dv, h0;
};

// The best slope a walk has found so far, and where (t = 0: the start value or the tangent at p).
struct WalkBest {
  double slope = -infinity;
  double t = 0.0;

  void raise(double s, double at) {
    if (s > slope) {
      slope = s;
      t = at;
    }
  }
};

// Where the walk ends (its t): the search radius where one is set, else with wrap a safety cap
// (and METHOD 3's start value for `best`); with clamp at most the border.
double walk_end(const PreparedMap& map, const Ray& ray, WalkBest& best) {
  const Options& options = map.options();
  const int col = ray.col, row = ray.row;
  const double du = ray.du, dv = ray.dv;
  double t_end = infinity;
  if (limited_range(options)) {
    t_end = *options.max_distance;
  } else if (options.borders == Borders::wrap) {
    best.slope = 0.0;  // METHOD 3: with wrap and unlimited range, theta_h >= 0
    t_end = 64.0 * std::max(map.width(), map.height());  // safety cap; the early exit ends sooner
  }
  if (options.borders == Borders::clamp) {
    // The surface ends at the border sample lines.
    if (du > 0) t_end = std::min(t_end, (map.width() - 1 - col) / du);
    if (du < 0) t_end = std::min(t_end, col / -du);
    if (dv > 0) t_end = std::min(t_end, (map.height() - 1 - row) / dv);
    if (dv < 0) t_end = std::min(t_end, row / -dv);
  }
  return t_end;
}

// The ray's stretch [t_a, t_b] over cell (i, j): raises `best` to the highest slope on it.
void search_cell(const PreparedMap& map, const Ray& ray, long long i, long long j, double t_a,
                 double t_b, WalkBest& best) {
  const double du = ray.du, dv = ray.dv, h0 = ray.h0;
  const Cell cell(map, i, j);
  // Origin relative to the cell corner: the fractions along the ray are a + t d.
  const double a_u = static_cast<double>(ray.col - i);
  const double a_v = static_cast<double>(ray.row - j);
  auto height_at = [&](double t) { return cell.value(a_u + t * du, a_v + t * dv); };

  // Cheap exact skip: (top - H0)/t is monotone in t, so if it is <= best at both ends no point
  // of this cell can rise above the horizon found so far.
  const double top = std::max({cell.h00, cell.h10, cell.h01, cell.h11});
  const bool can_rise =
      t_a == 0.0 || (top - h0) / t_a > best.slope || (top - h0) / t_b > best.slope;
  if (!can_rise) return;
  best.raise((height_at(t_b) - h0) / t_b, t_b);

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
    best.raise(quad_b, 0.0);
  } else if (quad_a != 0.0) {
    // d/dt (q - H0)/t = 0  <=>  A t^2 = C - H0: the only interior candidate.
    const double quad_c = cell.h00 + e_u * a_u + e_v * a_v + k * a_u * a_v;
    const double ratio = (quad_c - h0) / quad_a;
    if (ratio > 0.0) {
      const double t_star = std::sqrt(ratio);
      if (t_star > t_a && t_star < t_b) {
        best.raise((height_at(t_star) - h0) / t_star, t_star);
      }
    }
  }
}

double walk_horizon(const PreparedMap& map, int col, int row, double phi, double* where = nullptr) {
  const double du = direction_component(std::cos(phi));   // columns per unit t
  const double dv = direction_component(-std::sin(phi));  // rows per unit t
  const Ray ray{col, row, du, dv, map.at(col, row)};

  WalkBest best;
  const double t_end = walk_end(map, ray, best);
  if (!(t_end > 0.0)) {  // no sample (clamp pointing out at the border, or R <= 0)
    if (where) *where = 0.0;
    return best.slope;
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
    if (t_a > 0.0 && (map.highest() - ray.h0) / t_a <= best.slope) break;

    const double t_u = next_u();
    const double t_v = next_v();
    const double t_b = std::min({t_u, t_v, t_end});
    search_cell(map, ray, i, j, t_a, t_b, best);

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
  if (where) *where = best.t;
  return best.slope;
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

// What a bounce of add_bounces reads: the map, the albedo, the previous bounce's c and ao, and
// the D azimuths dphi apart.
struct BounceInputs {
  const PreparedMap& map;
  const std::vector<double>& albedo;   // one value per texel, or one value for all
  const std::vector<Vec3>& prev;       // c of the previous bounce
  const std::vector<double>* prev_ao;  // ao of the previous bounce; nullptr: no ao
  int directions;
  double dphi;
  double cap;  // the longest reach searched where the horizon gives none
};

// Bilinear at texel coordinates (x, y) of a per-texel quantity, with the border rule.
template <class Value>
double bilinear(const PreparedMap& map, Value value, double x, double y) {
  const int w = map.width(), h = map.height();
  const bool wrap = map.options().borders == Borders::wrap;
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
}

// The albedo rho at texel coordinates (x, y).
double albedo_at(const BounceInputs& in, double x, double y) {
  const std::vector<double>& albedo = in.albedo;
  return albedo.size() == 1 ? albedo[0]
                            : bilinear(
                                  in.map, [&](std::size_t i) { return albedo[i]; }, x, y);
}

// The distance at which the ray from (col, row) toward phi at slope `target` first meets the
// surface, searched up to `limit` (steps of 1/8 texel, growing slowly far out; the crossing
// interpolated linearly between samples); `fallback` when it does not within the limit.
double first_reach(const PreparedMap& map, int col, int row, double phi, double target,
                   double limit, double fallback) {
  const int w = map.width(), h = map.height();
  const bool wrap = map.options().borders == Borders::wrap;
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
}

// The front half's cosine-weighted solid angle of one slice, [theta_N, pi/2] (the consistent
// quadrature's denominator, as the ao of integrate_slices).
double front_cosine(const Vec3& n, double phi) {
  const double a = n[0] * std::cos(phi) + n[1] * std::sin(phi);
  const double theta1 = std::atan2(-a, n[2]);
  const double s1 = std::sin(theta1);
  return std::max(0.0, a * ((std::numbers::pi / 2 - theta1) / 2 - std::sin(2 * theta1) / 4) +
                           n[2] * (1 - s1 * s1) / 2);
}

// One texel's light of one bounce, before the normalisation: sum_k A_k rho(q_k) c(q_k) (and
// the same with ao(q_k)), and sum_k W_k.
struct Gathered {
  Vec3 sum{0, 0, 0};
  double sum_ao = 0.0, whole = 0.0;
};

Gathered gather_bounce(const BounceInputs& in, int col, int row) {
  const PreparedMap& map = in.map;
  const Vec3 n = normal_at(map, col, row);
  Gathered g;
  for (int k = 0; k < in.directions; ++k) {
    const double phi = in.dphi * (k + 0.5);
    double t_h = 0.0;
    const double slope = walk_horizon(map, col, row, phi, &t_h);
    g.whole += front_cosine(n, phi);
    const double a = occluded_cosine(n, slope, phi);
    if (!(a > 0.0)) continue;
    // The middle direction of the occluded interval, and the point it meets.
    const double ca = n[0] * std::cos(phi) + n[1] * std::sin(phi);
    const double theta1 = std::atan2(-ca, n[2]);
    const double theta_m = 0.5 * (theta1 + std::max(theta1, std::atan(slope)));
    const double t =
        first_reach(map, col, row, phi, std::tan(theta_m), t_h > 0.0 ? t_h : in.cap, t_h);
    const double x = col + t * direction_component(std::cos(phi));
    const double y = row - t * direction_component(std::sin(phi));
    const double weight = a * albedo_at(in, x, y);
    for (int j = 0; j < 3; ++j)
      g.sum[j] += weight * bilinear(
                               map, [&](std::size_t q) { return in.prev[q][j]; }, x, y);
    if (in.prev_ao)
      g.sum_ao += weight * bilinear(
                               map, [&](std::size_t q) { return (*in.prev_ao)[q]; }, x, y);
  }
  return g;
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

void add_bounces(const PreparedMap& map, int bounces, const std::vector<double>& albedo,
                 std::vector<Vec3>& c, std::vector<double>* ao) {
  const int w = map.width(), h = map.height(), d = map.options().directions;
  const std::size_t texels = static_cast<std::size_t>(w) * h;
  if (c.size() != texels || (ao && ao->size() != texels) ||
      (albedo.size() != 1 && albedo.size() != texels) || d < 1)
    throw Error(ErrorCode::internal, "reference::add_bounces: inconsistent sizes");
  const double cap = 64.0 * std::max(w, h);
  // Each bounce walks every texel's D horizons again (A_k and q_k, the same each time) rather
  // than keep D points per texel; rows are shared by the hardware threads.
  const double dphi = 2.0 * std::numbers::pi / d;
  const std::vector<Vec3> c0 = c;
  const std::vector<double> ao0 = ao ? *ao : std::vector<double>{};
  for (int b = 0; b < bounces; ++b) {
    const std::vector<Vec3> prev = c;
    const std::vector<double> prev_ao = ao ? *ao : std::vector<double>{};
    const BounceInputs in{map, albedo, prev, ao ? &prev_ao : nullptr, d, dphi, cap};
    std::atomic<int> next_row{0};
    auto worker = [&] {
      for (int row; (row = next_row.fetch_add(1)) < h;)
        for (int col = 0; col < w; ++col) {
          const std::size_t i = static_cast<std::size_t>(row) * w + col;
          const Gathered g = gather_bounce(in, col, row);
          const double k = g.whole > 0.0 ? 1.0 / g.whole : 0.0;
          for (int j = 0; j < 3; ++j) c[i][j] = c0[i][j] + k * g.sum[j];
          if (ao) (*ao)[i] = ao0[i] + k * g.sum_ao;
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
