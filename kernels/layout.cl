// The heights as the other kernels read them, laid out on the device from one upload of the
// dense texel heights (bake/device_layout.hpp states each layout; the border rule is the host's
// source_columns table, so it is defined once).

// Padded rows (row stride g.padded_stride): column j of row r is the texel in column source[j]
// of dense row r, guard columns included.
__kernel void pad_heights(HbGrid g, __global const int* source, __global const float* texels,
                          __global float* padded) {
  const int j = get_global_id(0), r = get_global_id(1);
  if (j >= g.padded_stride || r >= g.height) return;
  padded[r * g.padded_stride + j] = texels[r * g.width + source[j]];
}

// Column strips of the walk frame for steep azimuths, the map itself (horizon_sweep.cl): strip k,
// row r holds padded columns k LANES .. k LANES + 2 LANES - 1 of row r, rows contiguous; columns
// past the padded width repeat its last one.
__kernel void column_strips(HbGrid g, __global const float* padded, __global float* strips) {
  const int x = get_global_id(0), r = get_global_id(1);
  const int k = x / (2 * LANES), i = x - k * 2 * LANES;
  if (k >= (g.padded_stride + LANES - 1) / LANES || r >= g.height) return;
  const int j = min(k * LANES + i, g.padded_stride - 1);
  strips[((long)k * g.height + r) * 2 * LANES + i] = padded[r * g.padded_stride + j];
}

// The same for the transposed frame (shallow azimuths): its row r is the map's column r, its
// padded column j the map's row source[j] (the border rule across rows). Work-items along the
// map's columns, so that neighbours read neighbouring heights.
__kernel void column_strips_transposed(HbGrid g, __global const int* source,
                                       __global const float* padded, __global float* strips) {
  const int r = get_global_id(0), x = get_global_id(1);
  const int t_stride = g.height + 2 * g.guard;
  const int k = x / (2 * LANES), i = x - k * 2 * LANES;
  if (r >= g.width || k >= (t_stride + LANES - 1) / LANES) return;
  const int j = min(k * LANES + i, t_stride - 1);
  strips[((long)k * g.width + r) * 2 * LANES + i] =
      padded[source[j] * g.padded_stride + g.guard + r];
}

// A buffer of n floats set to zero: write-only, one float per work-item, so a fresh buffer's
// pages are first touched by every core (PoCL's clEnqueueFillBuffer runs on one thread: 4 GiB of
// slot planes took 3.3 s to fill, this 0.8 s).
__kernel void zero_floats(__global float* p, ulong n) {
  const size_t i = get_global_id(0);
  if (i < n) p[i] = 0.0f;
}
