// The engine's data layouts (bake/device_layout.hpp), checked without a device: guard columns
// follow the border rule and the sweep's direction table and line ranges cover the map.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "bake/device_layout.hpp"

namespace hbake::layout {
namespace {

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

TEST(DeviceLayout, SourceColumnsFollowTheBorderRule) {
  // Wrap: the guard holds the other side's columns, also when the guard is wider than the line;
  // clamp: the edge column.
  EXPECT_EQ(source_columns(9, 2, 5, true), (std::vector<int>{3, 4, 0, 1, 2, 3, 4, 0, 1}));
  EXPECT_EQ(source_columns(9, 2, 5, false), (std::vector<int>{0, 0, 0, 1, 2, 3, 4, 4, 4}));
  EXPECT_EQ(source_columns(7, 3, 1, true), (std::vector<int>(7, 0)));
  EXPECT_EQ(source_columns(8, 3, 2, true), (std::vector<int>{1, 0, 1, 0, 1, 0, 1, 0}));
}

TEST(DeviceLayout, StripBytesCoverTwoLaneWidthsPerStrip) {
  // 7 padded columns in strips of 2: 4 strips, each 3 rows of 4 floats.
  EXPECT_EQ(column_strip_bytes(7, 3, 2), 4u * 3u * 4u * sizeof(float));
  EXPECT_EQ(column_strip_bytes(8, 1, 4), 2u * 1u * 8u * sizeof(float));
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
