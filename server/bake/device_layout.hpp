// How a bake's data is laid out on the device, as pure functions of the map and the lane width
// (no device needed: tests/device_layout_test.cpp checks each). The kernels' side of every layout
// is in kernels/shared/hbake_params.h and kernels/common.cl.
#pragma once

#include <cstdint>
#include <vector>

#include "shared/hbake_params.h"

namespace hbake::layout {

// The map's grid for `lanes` texels per work-item: planar planes with stride rounded up to the
// lane width; heights with `lanes + 1` guard columns each side. h_max is left 0.
HbGrid make_grid(int width, int height, int lanes, bool wrap);

// The transpose's grid (the sweep's walk frame for shallow azimuths), same guards and lanes.
HbGrid transposed(const HbGrid& g);

// Heights (texel units, width x height, row-major) with the guard columns of `g` filled by the
// border rule (wrapped, or the edge value), row stride g.padded_stride.
std::vector<float> padded_heights(const std::vector<float>& heights, const HbGrid& g);
// The same for the transposed map: row r of the result is column r of the map.
std::vector<float> padded_transposed(const std::vector<float>& heights, const HbGrid& g);

// A padded layout re-stored in column strips for the sweep's walk (horizon_sweep.cl): strip k
// holds padded columns [k L, k L + 2 L) of every row, rows contiguous; columns past the padded
// width repeat its last one (never read unmasked).
std::vector<float> column_strips(const std::vector<float>& padded, int padded_stride, int rows,
                                 int lanes);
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
