// How a bake's data is laid out on the device, as pure functions of the map and the lane width
// (no device needed: tests/device_layout_test.cpp checks each). The kernels' side of every layout
// is in kernels/shared/hbake_params.h and kernels/common.cl.
#pragma once

#include <cstdint>
#include <vector>

#include "common/height_field.hpp"
#include "shared/hbake_params.h"

namespace hbake::layout {

// The map's grid for `lanes` texels per work-item: planar planes with stride rounded up to the
// lane width; heights with `lanes + 1` guard columns each side. h_max is left 0.
HbGrid make_grid(int width, int height, int lanes, bool wrap);

// The transpose's grid (the sweep's walk frame for shallow azimuths), same guards and lanes.
HbGrid transposed(const HbGrid& g);

// The border rule along a line of n samples padded by `guard` each side: for every padded
// column j, the line's sample it holds (wrapped, or the edge one). kernels/layout.cl lays out the
// heights from this table: padded rows (row stride g.padded_stride: column j of row r is texel
// (source[j], r)), and for the sweep's walk frames the same rows re-stored in column strips
// (strip k holds padded columns [k L, k L + 2 L) of every row, rows contiguous; columns past the
// padded width repeat its last one), for the map and its transpose (row r of the transpose is
// column r of the map, its padded column j the map's row source[j]).
std::vector<int> source_columns(int padded_stride, int guard, int n, bool wrap);
std::uint64_t column_strip_bytes(int padded_stride, int rows, int lanes);

// Component `component` of interleaved per-texel vectors (dense rows) as one planar plane of `g`
// (stride g.stride, padding zero).
std::vector<float> planar(const std::vector<float>& interleaved, int components, int component,
                          const HbGrid& g);

// One sweep azimuth phi_k = 2 pi (k + phase) / count: the walk frame B (the map, or its
// transpose for shallow azimuths, so that |line slope| <= 1 and a work-item's lanes are adjacent
// B-columns), the line slope, the walk direction and the step between samples.
struct SweepDirection {
  HbSweepDirection dir;
  int walk_sign;
  float step_length;
};
std::vector<SweepDirection> sweep_directions(int count, double phase);

// The lines of direction `d` to sweep in walk frame `b`: [first, last) B-columns at B-row 0. Wrap:
// one per B-column; clamp: every line that meets the map.
struct LineRange {
  int begin, end;
};
LineRange sweep_lines(const HbGrid& b, const HbSweepDirection& d);

}  // namespace hbake::layout

namespace hbake {

// Heights in texel units for the kernels: H = h * depth * width (METHOD 2), computed in double.
std::vector<float> texel_heights_f32(const HeightField& field, double depth);

}  // namespace hbake
