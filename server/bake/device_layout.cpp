#include "bake/device_layout.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace hbake::layout {

HbGrid make_grid(int width, int height, int lanes, bool wrap) {
  HbGrid g{};
  g.width = width;
  g.height = height;
  g.stride = (width + lanes - 1) / lanes * lanes;
  g.guard = lanes + 1;
  g.padded_stride = width + 2 * g.guard;
  g.wrap = wrap ? 1 : 0;
  g.search_slope = -std::numeric_limits<float>::infinity();
  return g;
}

HbGrid transposed(const HbGrid& g) {
  HbGrid t = g;
  t.width = g.height;
  t.height = g.width;
  t.padded_stride = t.width + 2 * g.guard;
  return t;
}

namespace {

// Padded column j of a line of n samples: wrapped, or clamped to the edge.
int source_column(int j, int guard, int n, bool wrap) {
  const int col = j - guard;
  return wrap ? ((col % n) + n) % n : std::clamp(col, 0, n - 1);
}

// source_column for every padded column, computed once per layout instead of once per sample.
std::vector<int> source_columns(int padded_stride, int guard, int n, bool wrap) {
  std::vector<int> cols(static_cast<std::size_t>(padded_stride));
  for (int j = 0; j < padded_stride; ++j)
    cols[static_cast<std::size_t>(j)] = source_column(j, guard, n, wrap);
  return cols;
}

}  // namespace

std::vector<float> padded_heights(const std::vector<float>& heights, const HbGrid& g) {
  const std::vector<int> cols = source_columns(g.padded_stride, g.guard, g.width, g.wrap != 0);
  std::vector<float> out(static_cast<std::size_t>(g.padded_stride) * g.height);
  for (int r = 0; r < g.height; ++r) {
    const float* row = heights.data() + static_cast<std::size_t>(r) * g.width;
    float* o = out.data() + static_cast<std::size_t>(r) * g.padded_stride;
    for (int j = 0; j < g.padded_stride; ++j) o[j] = row[cols[static_cast<std::size_t>(j)]];
  }
  return out;
}

std::vector<float> padded_transposed(const std::vector<float>& heights, const HbGrid& g) {
  const HbGrid t = transposed(g);
  const std::vector<int> rows = source_columns(t.padded_stride, g.guard, g.height, g.wrap != 0);
  std::vector<float> out(static_cast<std::size_t>(t.padded_stride) * t.height);
  // In tiles of 64 x 64, so that the map's rows are read a cache line at a time (a plain
  // column walk misses the cache on every sample: 0.2 s at 4096^2).
  constexpr int kTile = 64;
  for (int r0 = 0; r0 < t.height; r0 += kTile)  // r: a column of the map
    for (int j0 = 0; j0 < t.padded_stride; j0 += kTile) {
      const int r1 = std::min(t.height, r0 + kTile), j1 = std::min(t.padded_stride, j0 + kTile);
      for (int j = j0; j < j1; ++j) {
        const float* src =
            heights.data() + static_cast<std::size_t>(rows[static_cast<std::size_t>(j)]) * g.width;
        for (int r = r0; r < r1; ++r)
          out[static_cast<std::size_t>(r) * t.padded_stride + j] = src[r];
      }
    }
  return out;
}

std::vector<float> column_strips(const std::vector<float>& padded, int padded_stride, int rows,
                                 int lanes) {
  const int l = lanes, strips = (padded_stride + l - 1) / l;
  std::vector<float> out(static_cast<std::size_t>(strips) * rows * 2 * l);
  float* o = out.data();
  for (int k = 0; k < strips; ++k) {
    const int first = k * l, whole = std::min(2 * l, padded_stride - first);
    for (int r = 0; r < rows; ++r) {
      const float* src = padded.data() + static_cast<std::size_t>(r) * padded_stride;
      std::copy(src + first, src + first + whole, o);
      // Columns past the padded width repeat its last one (never read unmasked).
      std::fill(o + whole, o + 2 * l, src[padded_stride - 1]);
      o += 2 * l;
    }
  }
  return out;
}

std::uint64_t column_strip_bytes(int padded_stride, int rows, int lanes) {
  const std::uint64_t strips = (static_cast<std::uint64_t>(padded_stride) + lanes - 1) / lanes;
  return strips * static_cast<std::uint64_t>(rows) * 2 * lanes * sizeof(float);
}

std::vector<float> planar(const std::vector<float>& interleaved, int components, int component,
                          const HbGrid& g) {
  std::vector<float> out(static_cast<std::size_t>(g.stride) * g.height, 0.0f);
  for (int r = 0; r < g.height; ++r)
    for (int c = 0; c < g.width; ++c)
      out[static_cast<std::size_t>(r) * g.stride + c] =
          interleaved[static_cast<std::size_t>(components) *
                          (static_cast<std::size_t>(r) * g.width + c) +
                      component];
  return out;
}

std::vector<SweepDirection> sweep_directions(int count, double phase) {
  std::vector<SweepDirection> out;
  for (int k = 0; k < count; ++k) {
    const double phi = 2.0 * std::numbers::pi * (k + phase) / count;
    const double dcol = std::cos(phi), drow = -std::sin(phi);  // +y is up the image
    const bool transposed = std::abs(dcol) > std::abs(drow);
    const double along = transposed ? dcol : drow, across = transposed ? drow : dcol;
    double slope = across / along;
    if (std::abs(slope) < 1e-12) slope = 0.0;  // axis-aligned: lines through texel centres
    SweepDirection d{};
    // Snapped like the slope: cos(pi/2) is 6e-17, and the kernels test components against 0.
    auto snap = [](double v) { return static_cast<float>(std::abs(v) < 1e-12 ? 0.0 : v); };
    d.dir = {snap(std::cos(phi)), snap(std::sin(phi)), static_cast<float>(slope),
             transposed ? 1 : 0};
    d.walk_sign = along > 0 ? 1 : -1;
    d.step_length = static_cast<float>(std::sqrt(1.0 + slope * slope));
    out.push_back(d);
  }
  return out;
}

LineRange sweep_lines(const HbGrid& b, const HbSweepDirection& d) {
  if (b.wrap) return {0, b.width};
  // Every line that meets the map: B-column j + s r in [0, width - 1] for some row.
  const double s = d.line_slope;
  return {s > 0 ? static_cast<int>(std::floor(-s * (b.height - 1))) - 1 : -1,
          b.width + 1 + (s < 0 ? static_cast<int>(std::ceil(-s * (b.height - 1))) : 0)};
}

}  // namespace hbake::layout
