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

std::vector<int> source_columns(int padded_stride, int guard, int n, bool wrap) {
  std::vector<int> cols(static_cast<std::size_t>(padded_stride));
  for (int j = 0; j < padded_stride; ++j) {
    const int col = j - guard;
    cols[static_cast<std::size_t>(j)] = wrap ? ((col % n) + n) % n : std::clamp(col, 0, n - 1);
  }
  return cols;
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

namespace hbake {

std::vector<float> texel_heights_f32(const HeightField& field, double depth) {
  std::vector<float> out(field.values.size());
  const double scale = depth * field.width;
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = static_cast<float>(static_cast<double>(field.values[i]) * scale);
  return out;
}

}  // namespace hbake
