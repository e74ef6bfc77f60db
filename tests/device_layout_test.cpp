// The engine's data layouts (bake/device_layout.hpp), checked without a device: guard columns
// follow the border rule, the transpose is the transpose, strips hold the columns they name, and
// the sweep's direction table and line ranges cover the map.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "bake/device_layout.hpp"

namespace hbake::layout {
namespace {

std::vector<float> ramp(int w, int h) {
  std::vector<float> v(static_cast<std::size_t>(w) * h);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) v[static_cast<std::size_t>(r) * w + c] = 100.0f * r + c;
  return v;
}

TEST(DeviceLayout, GridRoundsTheStrideAndGuardsByTheLaneWidth) {
  const HbGrid g = make_grid(37, 5, 8, true);
  EXPECT_EQ(g.stride, 40);
  EXPECT_EQ(g.guard, 9);
  EXPECT_EQ(g.padded_stride, 37 + 18);
  EXPECT_EQ(g.wrap, 1);
  const HbGrid t = transposed(g);
  EXPECT_EQ(t.width, 5);
  EXPECT_EQ(t.height, 37);
  EXPECT_EQ(t.padded_stride, 5 + 18);
}

TEST(DeviceLayout, GuardColumnsFollowTheBorderRule) {
  const int w = 5, h = 3;
  const auto heights = ramp(w, h);
  for (bool wrap : {true, false}) {
    const HbGrid g = make_grid(w, h, 4, wrap);
    const auto p = padded_heights(heights, g);
    ASSERT_EQ(p.size(), static_cast<std::size_t>(g.padded_stride) * h);
    for (int r = 0; r < h; ++r)
      for (int j = 0; j < g.padded_stride; ++j) {
        const int col = j - g.guard;
        const int src = wrap ? ((col % w) + w) % w : std::clamp(col, 0, w - 1);
        EXPECT_EQ(p[static_cast<std::size_t>(r) * g.padded_stride + j], 100.0f * r + src)
            << wrap << " " << r << " " << j;
      }
  }
}

TEST(DeviceLayout, TransposedRowsAreTheMapsColumns) {
  const int w = 6, h = 4;
  const HbGrid g = make_grid(w, h, 2, true);
  const auto p = padded_transposed(ramp(w, h), g);
  const HbGrid t = transposed(g);
  for (int r = 0; r < w; ++r)
    for (int k = 0; k < h; ++k)  // inside the guards: row r of the transpose is column r
      EXPECT_EQ(p[static_cast<std::size_t>(r) * t.padded_stride + t.guard + k], 100.0f * k + r);
}

TEST(DeviceLayout, StripsHoldTwoLaneWidthsOfColumns) {
  const int stride = 7, rows = 3, lanes = 2;
  std::vector<float> padded(stride * rows);
  for (int i = 0; i < stride * rows; ++i) padded[i] = static_cast<float>(i);
  const auto s = column_strips(padded, stride, rows, lanes);
  EXPECT_EQ(s.size() * sizeof(float), column_strip_bytes(stride, rows, lanes));
  const int strips = (stride + lanes - 1) / lanes;
  ASSERT_EQ(static_cast<int>(s.size()), strips * rows * 2 * lanes);
  std::size_t o = 0;
  for (int k = 0; k < strips; ++k)
    for (int r = 0; r < rows; ++r)
      for (int j = 0; j < 2 * lanes; ++j)
        EXPECT_EQ(s[o++], padded[r * stride + std::min(k * lanes + j, stride - 1)]);
}

TEST(DeviceLayout, PlanarPlanesPadWithZero) {
  const HbGrid g = make_grid(3, 2, 4, false);
  const std::vector<float> v = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18};
  const auto y = planar(v, 3, 1, g);
  EXPECT_EQ(y, (std::vector<float>{2, 5, 8, 0, 11, 14, 17, 0}));
}

TEST(DeviceLayout, SweepDirectionsWalkShallowLinesInTheirFrame) {
  for (int count : {4, 7, 32})
    for (double phase : {0.0, 0.5}) {
      const auto dirs = sweep_directions(count, phase);
      ASSERT_EQ(static_cast<int>(dirs.size()), count);
      for (int k = 0; k < count; ++k) {
        const auto& d = dirs[static_cast<std::size_t>(k)];
        const double phi = 2.0 * std::numbers::pi * (k + phase) / count;
        EXPECT_LE(std::abs(d.dir.line_slope), 1.0f + 1e-6f);
        EXPECT_EQ(d.dir.transposed != 0, std::abs(std::cos(phi)) > std::abs(std::sin(phi)));
        EXPECT_NEAR(d.step_length, std::sqrt(1.0 + d.dir.line_slope * d.dir.line_slope), 1e-6);
        EXPECT_NEAR(d.dir.cos_phi, std::cos(phi), 1e-6);
      }
    }
}

// Clamp: every map texel lies on some swept line (B-column j + s r rounds into the range).
TEST(DeviceLayout, ClampLinesCoverEveryTexel) {
  const HbGrid b = make_grid(20, 13, 4, false);
  for (const auto& d : sweep_directions(16, 0.5)) {
    const LineRange lines = sweep_lines(b, d.dir);
    for (int r = 0; r < b.height; ++r) {
      const double s = d.dir.line_slope;
      EXPECT_LE(lines.begin + s * r, 0.0) << s;
      EXPECT_GE(lines.end - 1 + s * r, b.width - 1.0) << s;
    }
  }
  const HbGrid w = make_grid(20, 13, 4, true);
  const LineRange all = sweep_lines(w, sweep_directions(8, 0.5)[1].dir);
  EXPECT_EQ(all.begin, 0);
  EXPECT_EQ(all.end, 20);
}

}  // namespace
}  // namespace hbake::layout
