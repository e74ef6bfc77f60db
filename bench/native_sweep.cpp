// Scalar C++/OpenMP sweep and integration: see native_sweep.hpp. Written for clarity first and
// speed second, as a CPU implementation would be: one hull walk per line (a std::vector stack
// per thread), slot planes for a batch of 4 directions, then one pass over the texels that
// integrates the batch with its sums in registers.
#include "native_sweep.hpp"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "bake/device_layout.hpp"
#include "bake/engine.hpp"

namespace hbake::native {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr int kBatch = 4;        // directions per integration pass (the engine's group)
constexpr int kMinPreroll = 64;  // the engine's pre-roll floor (sweep_pass.cpp)

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

inline int wrap(int i, int n) {
  if (static_cast<unsigned>(i) < static_cast<unsigned>(n)) return i;  // the common case
  const int m = i % n;
  return m < 0 ? m + n : m;
}

// A row-major frame: the map, or its transpose (the walk frame of shallow azimuths).
struct Frame {
  int width = 0, height = 0;
  std::vector<float> h;
  float at(int row, int col) const { return h[static_cast<std::size_t>(row) * width + col]; }
};

// Height of line j at (unwrapped) frame row r: linear along the row, as the engine samples it.
inline float line_sample(const Frame& b, float slope, int j, int r, int* col_out) {
  const float base = slope * static_cast<float>(r);
  const float whole = std::floor(base), f = base - whole;
  const int row = wrap(r, b.height);
  const int col = wrap(j + static_cast<int>(whole), b.width);
  const int col1 = col + 1 == b.width ? 0 : col + 1;
  *col_out = col;
  const float a0 = b.at(row, col), a1 = b.at(row, col1);
  return a0 + f * (a1 - a0);
}

struct HullPoint {
  float x, h;
};

// Sweeps every line of direction d: for each map texel position a line sample lands on, the
// height of its horizon point and its distance along the line (top, dist).
void sweep_direction(const Frame& b, const layout::SweepDirection& d, float h_max, int map_width,
                     float* top, float* dist) {
  const float s = d.dir.line_slope, step = d.step_length;
  const int sigma = d.walk_sign;
  const int cap = 2 * std::max(b.width, b.height);
#pragma omp parallel
  {
    std::vector<HullPoint> hull;
    hull.reserve(1024);
#pragma omp for schedule(dynamic, 16)
    for (int j = 0; j < b.width; ++j) {
      // Pre-roll until the early-exit bound proves the first output sample exact.
      const int r0 = sigma > 0 ? b.height - 1 : 0;
      int col = 0;
      const float h0 = line_sample(b, s, j, r0, &col);
      const float bound = h_max - h0;
      float best = 0.0f;
      int preroll = std::max(cap, 1);
      for (int k = 1; k < cap; ++k) {
        const float t = static_cast<float>(k) * step;
        best = std::max(best, (line_sample(b, s, j, r0 + sigma * k, &col) - h0) / t);
        if (!(bound > best * t)) {
          preroll = k;
          break;
        }
      }
      preroll = std::max(preroll, std::min(kMinPreroll, cap));
      const int r_first = r0 + sigma * preroll, steps = preroll + b.height;
      hull.clear();
      for (int k = 0; k < steps; ++k) {
        const int r = r_first - sigma * k;
        const float h = line_sample(b, s, j, r, &col);
        const float x = static_cast<float>(k);
        // Pop the top while it lies on or below the chord from here to the point beneath it.
        while (hull.size() >= 2) {
          const HullPoint& t1 = hull[hull.size() - 1];
          const HullPoint& t2 = hull[hull.size() - 2];
          if ((t1.h - h) * (x - t2.x) <= (t2.h - h) * (x - t1.x))
            hull.pop_back();
          else
            break;
        }
        if (r >= 0 && r < b.height) {
          float top_h = -kInf, d_out = 1.0f;
          if (!hull.empty()) {
            top_h = hull.back().h;
            d_out = (x - hull.back().x) * step;
          }
          // Frame row r, column col is map (col, r), or (r, col) transposed.
          const std::size_t i = d.dir.transposed ? static_cast<std::size_t>(col) * map_width + r
                                                 : static_cast<std::size_t>(r) * map_width + col;
          top[i] = top_h;
          dist[i] = d_out;
        }
        hull.push_back({x, h});
      }
    }
  }
}

// Cephes-style atan2 for y >= 0 from +, -, *, / only (result in [0, pi]).
inline float atan2_upper(float y, float x) {
  const float ax = std::fabs(x);
  const bool steep = y > ax;
  const float z = steep ? ax / y : y / ax;
  const bool mid = z > 0.41421356f;
  const float v = mid ? (z - 1.0f) / (z + 1.0f) : z;
  const float v2 = v * v;
  float a = (((8.05374449538e-2f * v2 - 1.38776856032e-1f) * v2 + 1.99777106478e-1f) * v2 -
             3.33329491539e-1f) *
                v2 * v +
            v;
  if (mid) a += 0.78539816f;
  if (steep) a = 1.57079633f - a;
  if (x < 0.0f) a = 3.14159265f - a;
  return y == 0.0f && x >= 0.0f ? 0.0f : a;
}

inline float one_minus_sin(float s, float c) {
  return s > 0.0f ? c * c / (1.0f + s) : 1.0f - s;
}

// The elementary integrals over [theta1, theta2] with weight cos theta (METHOD 4, factored so
// nothing cancels when the angles are close, METHOD 8).
struct Theta {
  float p, q, tz, uz, ur;
};
inline Theta theta_integrals(float s1, float c1, float s2, float c2) {
  const float ds = s2 - s1, dc = c1 - c2;
  const float sin_d = s2 * c1 - c2 * s1, cos_sum = c1 * c2 - s1 * s2;
  const float dtheta = atan2_upper(sin_d, c1 * c2 + s1 * s2);
  const bool upper = s1 + s2 >= 0.0f;
  const float u1 = upper ? one_minus_sin(s1, c1) : one_minus_sin(-s1, c1);
  const float u2 = upper ? one_minus_sin(s2, c2) : one_minus_sin(-s2, c2);
  Theta t{};
  t.p = ds * (u1 + u2 - (u1 * u1 + u1 * u2 + u2 * u2) * (1.0f / 3.0f));
  t.q = dc * (c1 * c1 + c1 * c2 + c2 * c2) * (1.0f / 3.0f);
  t.tz = ds * (s1 * s1 + s1 * s2 + s2 * s2) * (1.0f / 3.0f);
  t.uz = ds * (s1 + s2) * 0.5f;
  t.ur = 0.5f * dtheta + 0.5f * cos_sum * sin_d;
  return t;
}

// Per-texel sums of one group of directions: occluded and whole front half (c and ao).
struct Sums {
  float cx = 0, cy = 0, cz = 0, fcx = 0, fcy = 0, fcz = 0, ao = 0, fao = 0;
};
constexpr int kAcc = 8;

inline void integrate(Sums& sum, float nx, float ny, float nz, float slope, float cos_phi,
                      float sin_phi) {
  const float a = nx * cos_phi + ny * sin_phi;
  const float inv_r = 1.0f / std::sqrt(a * a + nz * nz);
  const float s1 = -a * inv_r, c1 = nz * inv_r;
  float s2 = s1, c2 = c1;
  if (slope * c1 > s1) {  // the horizon is above the tangent plane
    if (std::fabs(slope) > 1.0f) {
      const float r = 1.0f / slope, inv_h = 1.0f / std::sqrt(1.0f + r * r);
      s2 = std::copysign(inv_h, slope);
      c2 = std::fabs(r) * inv_h;
    } else {
      const float inv_h = 1.0f / std::sqrt(1.0f + slope * slope);
      s2 = slope * inv_h;
      c2 = inv_h;
    }
  }
  const Theta o = theta_integrals(s1, c1, s2, c2);
  const Theta f = theta_integrals(s1, c1, 1.0f, 0.0f);
  const float mr = a * o.p + nz * o.q, fmr = a * f.p + nz * f.q;
  sum.cx += mr * cos_phi;
  sum.cy += mr * sin_phi;
  sum.cz += a * o.q + nz * o.tz;
  sum.fcx += fmr * cos_phi;
  sum.fcy += fmr * sin_phi;
  sum.fcz += a * f.q + nz * f.tz;
  const float whole = std::max(a * f.ur + nz * f.uz, 0.0f);
  sum.fao += whole;
  sum.ao += std::clamp(a * o.ur + nz * o.uz, 0.0f, whole);
}

struct Geometry {
  int width, height;
  const std::vector<float>& h;  // the map, row-major, texel units
  float at(int row, int col) const {
    return h[static_cast<std::size_t>(wrap(row, height)) * width + wrap(col, width)];
  }
};

// tan(theta_h) at texel (col, row) from the slot planes of one direction: both neighbouring
// lines' horizon points seen from the texel, interpolated, then the derivative at the texel.
inline float texel_slope(const Geometry& g, const layout::SweepDirection& d, const float* top,
                         const float* dist, int col, int row) {
  const float ht = g.at(row, col);
  const float hl = g.at(row, col - 1), hr = g.at(row, col + 1);
  const float hu = g.at(row - 1, col), hd = g.at(row + 1, col);
  const std::size_t cur = static_cast<std::size_t>(row) * g.width + col;
  std::size_t prev = 0;
  float f = 0.0f, ex = 1.0f, ey = 0.0f;
  if (!d.dir.transposed) {
    const float base = d.dir.line_slope * static_cast<float>(row);
    f = base - std::floor(base);
    prev = static_cast<std::size_t>(row) * g.width + wrap(col - 1, g.width);
  } else {
    const float base = d.dir.line_slope * static_cast<float>(col);
    f = base - std::floor(base);
    prev = static_cast<std::size_t>(wrap(row - 1, g.height)) * g.width + col;
    ex = 0.0f;
    ey = -1.0f;
  }
  const float cp = d.dir.cos_phi, sp = d.dir.sin_phi;
  const float along = ex * cp + ey * sp, side = -ex * sp + ey * cp;
  const float g_perp = -0.5f * (hr - hl) * sp + 0.5f * (hu - hd) * cp;
  const float s_prev =
      (top[prev] - ht - g_perp * ((f - 1.0f) * side)) / (dist[prev] + (f - 1.0f) * along);
  const float s_cur = (top[cur] - ht - g_perp * (f * side)) / (dist[cur] + f * along);
  const bool prev_ok = s_prev > -kInf, cur_ok = s_cur > -kInf;
  float slope = -kInf;
  if (prev_ok && cur_ok)
    slope = s_cur + f * (s_prev - s_cur);
  else if (cur_ok)
    slope = s_cur;
  else if (prev_ok)
    slope = s_prev;
  slope = std::max(slope, 0.0f);  // wrap, unlimited range: theta_h >= 0
  // The surface right at the texel: the directional derivative of the bilinear patch ahead.
  const float dcol = cp, drow = -sp;
  const int sc = dcol > 0.0f ? 1 : -1, r1 = row + (drow > 0.0f ? 1 : -1);
  const float deriv =
      std::fabs(dcol) * (g.at(row, col + sc) - ht) + std::fabs(drow) * (g.at(r1, col) - ht);
  return std::max(slope, deriv);
}

}  // namespace

Maps bake(const HeightField& field, double depth, int directions) {
  const auto t_total = Clock::now();
  const int w = field.width, h = field.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  Maps m;
  m.width = w;
  m.height = h;
  const std::vector<float> heights = texel_heights_f32(field, depth);
  const float h_max = *std::max_element(heights.begin(), heights.end());
  const Geometry g{w, h, heights};

  Frame map{w, h, heights}, map_t{h, w, std::vector<float>(n)};
#pragma omp parallel for
  for (int c = 0; c < w; ++c)
    for (int r = 0; r < h; ++r)
      map_t.h[static_cast<std::size_t>(c) * h + r] = heights[static_cast<std::size_t>(r) * w + c];

  // Normals from central differences (METHOD 2), wrap.
  m.normal.resize(3 * n);
#pragma omp parallel for
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const float dx = w == 1 ? 0.0f : 0.5f * (g.at(r, c + 1) - g.at(r, c - 1));
      const float dy = h == 1 ? 0.0f : 0.5f * (g.at(r - 1, c) - g.at(r + 1, c));
      const float inv = 1.0f / std::sqrt(dx * dx + dy * dy + 1.0f);
      float* o = &m.normal[3 * (static_cast<std::size_t>(r) * w + c)];
      o[0] = -dx * inv;
      o[1] = -dy * inv;
      o[2] = inv;
    }

  const auto t_integrate = Clock::now();
  const auto table = layout::sweep_directions(directions, 0.5);
  std::vector<float> top(n * kBatch), dist(n * kBatch), acc(n * kAcc, 0.0f);
  for (int d0 = 0; d0 < directions; d0 += kBatch) {
    const int d1 = std::min(directions, d0 + kBatch);
    const auto t_sweep = Clock::now();
    for (int k = d0; k < d1; ++k) {
      const auto& d = table[static_cast<std::size_t>(k)];
      sweep_direction(d.dir.transposed ? map_t : map, d, h_max, w, &top[(k - d0) * n],
                      &dist[(k - d0) * n]);
    }
    m.sweep_s += since(t_sweep);
#pragma omp parallel for schedule(static)
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c) {
        const std::size_t i = static_cast<std::size_t>(r) * w + c;
        const float* nrm = &m.normal[3 * i];
        Sums sum;
        for (int k = d0; k < d1; ++k) {
          const auto& d = table[static_cast<std::size_t>(k)];
          const float slope = texel_slope(g, d, &top[(k - d0) * n], &dist[(k - d0) * n], c, r);
          integrate(sum, nrm[0], nrm[1], nrm[2], slope, d.dir.cos_phi, d.dir.sin_phi);
        }
        float* a = &acc[kAcc * i];
        a[0] += sum.cx;
        a[1] += sum.cy;
        a[2] += sum.cz;
        a[3] += sum.fcx;
        a[4] += sum.fcy;
        a[5] += sum.fcz;
        a[6] += sum.ao;
        a[7] += sum.fao;
      }
  }
  m.horizon_integrate_s = since(t_integrate);

  // The consistent quadrature (docs/numerics.md): X = X0 - k Q + w (k F - X0).
  const float k = 3.0f / static_cast<float>(directions);
  m.shadowed_normal.resize(3 * n);
  m.bent_normal.resize(3 * n);
  m.ao.resize(n);
#pragma omp parallel for
  for (std::ptrdiff_t ii = 0; ii < static_cast<std::ptrdiff_t>(n); ++ii) {
    const auto i = static_cast<std::size_t>(ii);
    const float* nrm = &m.normal[3 * i];
    const float* a = &acc[kAcc * i];
    const float nq = nrm[0] * a[0] + nrm[1] * a[1] + nrm[2] * a[2];
    const float nf = nrm[0] * a[3] + nrm[1] * a[4] + nrm[2] * a[5];
    const float wc = nq > 0.0f ? nq / nf : 0.0f;
    float c[3], len2 = 0.0f;
    for (int j = 0; j < 3; ++j) {
      c[j] = nrm[j] - k * a[j] + wc * (k * a[3 + j] - nrm[j]);
      m.shadowed_normal[3 * i + j] = c[j];
      len2 += c[j] * c[j];
    }
    const float len = std::sqrt(len2);
    for (int j = 0; j < 3; ++j) m.bent_normal[3 * i + j] = len > 0.0f ? c[j] / len : nrm[j];
    m.ao[i] = 1.0f - (a[6] > 0.0f ? a[6] / a[7] : 0.0f);
  }
  m.total_s = since(t_total);
  return m;
}

Agreement compare(const Maps& native, const std::vector<MapImage>& engine_maps) {
  auto diff = [&](const std::vector<float>& ours, const std::string& name) {
    const auto it = std::find_if(engine_maps.begin(), engine_maps.end(),
                                 [&](const MapImage& m) { return m.name == name; });
    if (it == engine_maps.end() || it->pixels.size() != ours.size())
      throw std::runtime_error("native::compare: the engine's bake has no " + name +
                               " map of the baseline's size");
    Difference d;
    double sum = 0.0;
    std::size_t over = 0;
    for (std::size_t i = 0; i < ours.size(); ++i) {
      const double e = std::abs(static_cast<double>(ours[i]) - it->pixels[i]);
      d.max_abs = std::max(d.max_abs, std::isnan(e) ? kInf : e);
      sum += e * e;
      over += !(e <= 1e-3);
    }
    const auto count = static_cast<double>(std::max<std::size_t>(ours.size(), 1));
    d.rms = std::sqrt(sum / count);
    d.over_1e3 = static_cast<double>(over) / count;
    return d;
  };
  return {diff(native.shadowed_normal, "shadowed_normal"), diff(native.ao, "ao"),
          diff(native.bent_normal, "bent_normal")};
}

}  // namespace hbake::native
