// Normals from central differences of H (texel units), METHOD 2. clamp: one-sided at the
// border; an axis one texel long has zero slope. +y is up the image (toward row - 1).
inline float axis_slope(HbGrid g, __global const float* heights, int col, int row, int dcol,
                        int drow, int n, int pos) {
  if (g.wrap) {
    if (n == 1) return 0.0f;
    return 0.5f * (texel_height_near(g, heights, col + dcol, row + drow) -
                   texel_height_near(g, heights, col - dcol, row - drow));
  }
  const int lo = max(pos - 1, 0), hi = min(pos + 1, n - 1);
  if (hi == lo) return 0.0f;
  const int back = pos - lo, ahead = hi - pos;
  return (texel_height_near(g, heights, col + ahead * dcol, row + ahead * drow) -
          texel_height_near(g, heights, col - back * dcol, row - back * drow)) /
         (float)(hi - lo);
}

__kernel void compute_normals(HbGrid g, __global const float* heights, __global float* nx,
                              __global float* ny, __global float* nz) {
  const int col = get_global_id(0), row = get_global_id(1);
  if (col >= g.width || row >= g.height) return;
  const float dhdx = axis_slope(g, heights, col, row, 1, 0, g.width, col);
  // Up the image is row - 1: step "ahead" by drow = -1.
  const float dhdy = axis_slope(g, heights, col, row, 0, -1, g.height, g.height - 1 - row);
  const float inv = 1.0f / sqrt(dhdx * dhdx + dhdy * dhdy + 1.0f);
  const int i = row * g.stride + col;
  nx[i] = -dhdx * inv;
  ny[i] = -dhdy * inv;
  nz[i] = inv;
}
