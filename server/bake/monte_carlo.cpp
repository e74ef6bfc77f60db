#include "bake/monte_carlo.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <functional>
#include <limits>
#include <numbers>
#include <vector>

#include "common/error.hpp"

namespace hbake::monte_carlo {
namespace {

using reference::Vec3;

constexpr double infinity = std::numeric_limits<double>::infinity();

// splitmix64: seeds the generator state from one 64-bit value.
std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// xoshiro256** (Blackman & Vigna): fast, good statistics, deterministic for a given seed.
class Random {
 public:
  explicit Random(std::uint64_t seed) {
    for (auto& word : state_) word = splitmix64(seed);
  }

  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

  std::uint64_t next() {
    const std::uint64_t result = rotl(state_[1] * 5, 7) * 9;
    const std::uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = rotl(state_[3], 45);
    return result;
  }

  std::uint64_t state_[4];
};

// The height samples in texel units with the border rule (kept apart from the reference's walk).
struct Terrain {
  int width = 0;
  int height = 0;
  Borders borders = Borders::wrap;
  std::vector<double> samples;
  double highest = 0.0;

  Terrain(const HeightField& field, const reference::Options& options)
      : width(field.width),
        height(field.height),
        borders(options.borders),
        samples(reference::texel_heights(field, options.depth)),
        highest(*std::max_element(samples.begin(), samples.end())) {}

  double sample(long long col, long long row) const {
    if (borders == Borders::wrap) {
      col = ((col % width) + width) % width;
      row = ((row % height) + height) % height;
    } else {
      // Only reached for cells along the last sample line, where the far corners weigh zero.
      col = std::min<long long>(std::max<long long>(col, 0), width - 1);
      row = std::min<long long>(std::max<long long>(row, 0), height - 1);
    }
    return samples[static_cast<std::size_t>(row * width + col)];
  }
};

// The first root in [0, length] of f(x) = alpha x^2 + beta x + gamma, given that f > 0 somewhere
// there and f(0) = gamma <= 0 (the ray is above the surface where the piece starts).
double first_crossing(double alpha, double beta, double gamma, double length) {
  if (gamma >= 0.0) return 0.0;
  if (alpha == 0.0) return std::clamp(-gamma / beta, 0.0, length);
  const double disc = std::max(0.0, beta * beta - 4.0 * alpha * gamma);
  // Both roots without cancellation; the smallest one in range.
  const double q = -0.5 * (beta + std::copysign(std::sqrt(disc), beta));
  double best = length;
  for (const double r : {q / alpha, q != 0.0 ? gamma / q : length})
    if (r >= 0.0 && r <= length) best = std::min(best, r);
  return best;
}

// A ray from texel (col, row) at height h0, in s = horizontal distance in texels: grid motion
// (du, dv) per unit s, and ray rise per unit s.
struct FlatRay {
  int col, row;
  double du, dv, rise, h0;
};

// An infinite max_distance means unlimited (as in the reference).
bool limited_range(const reference::Options& options) {
  return options.max_distance && std::isfinite(*options.max_distance);
}

// Where the ray's search ends (its s): the search radius where one is set, else with wrap the
// reference's safety cap; no farther than where it rises above the highest sample, nor (clamp)
// than where it leaves the map.
double ray_end(const Terrain& terrain, const reference::Options& options, const FlatRay& ray) {
  const int col = ray.col, row = ray.row;
  const double du = ray.du, dv = ray.dv, rise = ray.rise;
  double s_end = infinity;
  if (limited_range(options)) {
    s_end = *options.max_distance;
  } else if (terrain.borders == Borders::wrap) {
    s_end = 64.0 * std::max(terrain.width, terrain.height);  // the same safety cap as the reference
  }
  // Above the highest sample the ray can no longer meet the surface.
  if (rise > 0.0) s_end = std::min(s_end, (terrain.highest - ray.h0) / rise);
  if (terrain.borders == Borders::clamp) {
    // The ray ends where it leaves [0,W-1] x [0,H-1].
    const double u_limit = du > 0 ? terrain.width - 1 - col : col;
    const double v_limit = dv > 0 ? terrain.height - 1 - row : row;
    if (du != 0.0) s_end = std::min(s_end, u_limit / std::abs(du));
    if (dv != 0.0) s_end = std::min(s_end, v_limit / std::abs(dv));
  }
  return s_end;
}

// Whether the piece [s_a, s_b] of the ray, inside one cell, meets the surface; hit: where.
bool piece_blocked(const Terrain& terrain, const FlatRay& ray, double s_a, double s_b,
                   double* hit) {
  const int col = ray.col, row = ray.row;
  const double du = ray.du, dv = ray.dv, rise = ray.rise, h0 = ray.h0;
  const double s_mid = 0.5 * (s_a + s_b);
  const double i = std::floor(col + s_mid * du);
  const double j = std::floor(row + s_mid * dv);
  const auto ci = static_cast<long long>(i);
  const auto cj = static_cast<long long>(j);
  const double h00 = terrain.sample(ci, cj);
  const double h10 = terrain.sample(ci + 1, cj);
  const double h01 = terrain.sample(ci, cj + 1);
  const double h11 = terrain.sample(ci + 1, cj + 1);
  // Surface minus ray on this piece, f(x) = alpha x^2 + beta x + gamma, x = s - s_a in [0, L].
  const double fu = col + s_a * du - i;
  const double fv = row + s_a * dv - j;
  const double k = h00 - h10 - h01 + h11;
  const double alpha = k * du * dv;
  const double beta = (h10 - h00 + k * fv) * du + (h01 - h00 + k * fu) * dv - rise;
  const double length = s_b - s_a;
  if (s_a == 0.0) {
    // The ray starts on the surface (f(0) = 0 exactly), so look at f(x)/x = alpha x + beta.
    if (beta > 0.0 || alpha * length + beta > 0.0) {
      // Below the surface at once, or where alpha x + beta turns positive.
      if (hit) *hit = beta > 0.0 ? 0.0 : std::clamp(-beta / alpha, 0.0, length);
      return true;
    }
    return false;
  }
  const double gamma =
      (h00 + (h10 - h00) * fu + (h01 - h00) * fv + k * fu * fv) - (h0 + rise * s_a);
  double top = std::max(gamma, gamma + length * (beta + alpha * length));
  if (alpha < 0.0) {
    const double x_vertex = -beta / (2.0 * alpha);
    if (x_vertex > 0.0 && x_vertex < length) {
      top = std::max(top, gamma - beta * beta / (4.0 * alpha));
    }
  }
  if (top > 0.0) {
    if (hit) *hit = s_a + first_crossing(alpha, beta, gamma, length);
    return true;
  }
  return false;
}

// hit: where a blocked ray first meets the surface, as a horizontal distance (texels).
bool blocked_on(const Terrain& terrain, const reference::Options& options, int col, int row,
                const Vec3& omega, double* hit = nullptr) {
  const double horizontal = std::hypot(omega[0], omega[1]);
  if (hit) *hit = 0.0;
  if (horizontal == 0.0) return omega[2] <= 0.0;  // straight up escapes; straight down is inside
  // Parameter s = horizontal distance in texels. Grid motion per unit s, and ray rise per unit s.
  const double du = omega[0] / horizontal;
  const double dv = -omega[1] / horizontal;
  const double rise = omega[2] / horizontal;
  const FlatRay ray{col, row, du, dv, rise, terrain.sample(col, row)};

  const bool endless = !limited_range(options) && terrain.borders == Borders::wrap;
  // A ray that does not climb sinks below the lowest point of the endless tiled surface; its
  // hit point, when asked for, is found by the walk below (within the cap).
  if (endless && rise <= 0.0 && !hit) return true;
  const double s_end = ray_end(terrain, options, ray);
  if (!(s_end > 0.0)) return false;

  // Split the ray where it crosses grid lines; the cell of each piece is read off its midpoint.
  long long lines_u = 1;
  long long lines_v = 1;
  double s_a = 0.0;
  while (s_a < s_end) {
    const double cross_u = du != 0.0 ? lines_u / std::abs(du) : infinity;
    const double cross_v = dv != 0.0 ? lines_v / std::abs(dv) : infinity;
    const double s_b = std::min({cross_u, cross_v, s_end});
    if (cross_u <= s_b) ++lines_u;
    if (cross_v <= s_b) ++lines_v;
    if (s_b > s_a && piece_blocked(terrain, ray, s_a, s_b, hit)) return true;
    s_a = s_b;
  }
  if (hit && endless && rise <= 0.0) {
    *hit = -1.0;  // blocked (it never climbs), but not within the cap: no hit point
    return true;
  }
  return false;
}

// Orthonormal frame (t, b, n) around a unit n (Duff et al. 2017, branchless).
void frame_around(const Vec3& n, Vec3& t, Vec3& b) {
  const double sign = std::copysign(1.0, n[2]);
  const double a = -1.0 / (sign + n[2]);
  const double c = n[0] * n[1] * a;
  t = {1.0 + sign * n[0] * n[0] * a, sign * c, -sign * n[0]};
  b = {c, sign + n[1] * n[1] * a, -n[1]};
}

// A direction cosine-distributed about n (frame t, b, n): uniform on the unit disc, lifted to
// the hemisphere.
Vec3 cosine_ray(Random& random, const Vec3& n, const Vec3& t, const Vec3& b) {
  const double u1 = random.uniform();
  const double u2 = random.uniform();
  const double radius = std::sqrt(u1);
  const double angle = 2.0 * std::numbers::pi * u2;
  const double x = radius * std::cos(angle);
  const double y = radius * std::sin(angle);
  const double z = std::sqrt(1.0 - u1);
  return {x * t[0] + y * b[0] + z * n[0], x * t[1] + y * b[1] + z * n[1],
          x * t[2] + y * b[2] + z * n[2]};
}

void check_texel(const HeightField& field, int col, int row) {
  if (col < 0 || col >= field.width || row < 0 || row >= field.height) {
    throw Error(ErrorCode::internal, "monte_carlo: texel outside the map");
  }
}

void check_range(const reference::Options& options) {
  if (options.max_distance && std::isnan(*options.max_distance)) {
    throw Error(ErrorCode::invalid_spec, "monte_carlo: max_distance is NaN", "max_distance");
  }
}

}  // namespace

bool ray_blocked(const HeightField& field, const reference::Options& options, int col, int row,
                 const reference::Vec3& omega) {
  check_texel(field, col, row);
  check_range(options);
  return blocked_on(Terrain(field, options), options, col, row, omega);
}

Estimate estimate_texel(const HeightField& field, const reference::Options& options, int col,
                        int row, int rays, std::uint64_t seed) {
  check_texel(field, col, row);
  check_range(options);
  if (rays < 2) throw Error(ErrorCode::internal, "monte_carlo: need at least 2 rays");
  const Terrain terrain(field, options);
  const Vec3 n = reference::normal_at(field, options, col, row);
  Vec3 t, b;
  frame_around(n, t, b);

  Random random(seed);
  double sum[4] = {0, 0, 0, 0};  // V omega_x, V omega_y, V omega_z, V
  double sum_squares[4] = {0, 0, 0, 0};
  for (int r = 0; r < rays; ++r) {
    const Vec3 omega = cosine_ray(random, n, t, b);
    if (blocked_on(terrain, options, col, row, omega)) continue;
    for (int c = 0; c < 3; ++c) {
      sum[c] += omega[c];
      sum_squares[c] += omega[c] * omega[c];
    }
    sum[3] += 1.0;
    sum_squares[3] += 1.0;
  }

  // Mean and standard error of the mean from the sample variance.
  auto mean_and_error = [&](int c, double scale, double& mean, double& error) {
    const double m = sum[c] / rays;
    const double variance = std::max(0.0, (sum_squares[c] - rays * m * m) / (rays - 1));
    mean = scale * m;
    error = scale * std::sqrt(variance / rays);
  };
  Estimate estimate;
  for (int c = 0; c < 3; ++c) {
    // c = (3/2) E[V omega] (METHOD 6).
    mean_and_error(c, 1.5, estimate.shadowed_normal[c], estimate.shadowed_normal_stderr[c]);
  }
  mean_and_error(3, 1.0, estimate.ao, estimate.ao_stderr);
  return estimate;
}

void trace_hits(const HeightField& field, const reference::Options& options, int col, int row,
                int rays, std::uint64_t seed,
                const std::function<void(double qx, double qy)>& hit) {
  check_texel(field, col, row);
  check_range(options);
  const Terrain terrain(field, options);
  const Vec3 n = reference::normal_at(field, options, col, row);
  Vec3 t, b;
  frame_around(n, t, b);
  Random random(seed);
  for (int r = 0; r < rays; ++r) {
    const Vec3 omega = cosine_ray(random, n, t, b);
    double s = 0.0;
    if (!blocked_on(terrain, options, col, row, omega, &s)) continue;
    if (s < 0.0) s = 0.0;  // blocked far beyond the cap: the texel's own values stand in
    const double horizontal = std::hypot(omega[0], omega[1]);
    hit(col + (horizontal > 0 ? s * omega[0] / horizontal : 0.0),
        row - (horizontal > 0 ? s * omega[1] / horizontal : 0.0));
  }
}

Estimate bounce_term(const HeightField& field, const reference::Options& options, int col, int row,
                     int rays, std::uint64_t seed, double albedo,
                     const std::function<reference::Vec3(double x, double y)>& c0_at,
                     const std::function<double(double x, double y)>& ao0_at) {
  if (rays < 2) throw Error(ErrorCode::internal, "monte_carlo: need at least 2 rays");
  double sum[4] = {0, 0, 0, 0}, sum_squares[4] = {0, 0, 0, 0};
  trace_hits(field, options, col, row, rays, seed, [&](double qx, double qy) {
    const Vec3 c0 = c0_at(qx, qy);
    const double v[4] = {albedo * c0[0], albedo * c0[1], albedo * c0[2], albedo * ao0_at(qx, qy)};
    for (int c = 0; c < 4; ++c) {
      sum[c] += v[c];
      sum_squares[c] += v[c] * v[c];
    }
  });
  // (rho / pi) int_occluded f(q) (omega . N) d omega = E[blocked x rho f(q)] over rays with the
  // cosine density (omega . N) / pi.
  Estimate e;
  auto mean_and_error = [&](int c, double& mean, double& error) {
    const double m = sum[c] / rays;
    mean = m;
    error = std::sqrt(std::max(0.0, (sum_squares[c] - rays * m * m) / (rays - 1)) / rays);
  };
  for (int c = 0; c < 3; ++c) mean_and_error(c, e.shadowed_normal[c], e.shadowed_normal_stderr[c]);
  mean_and_error(3, e.ao, e.ao_stderr);
  return e;
}

}  // namespace hbake::monte_carlo
