// The cavity map (maps.cpp "cavity", docs/method.md "Cavity"): how far a texel sits below the
// mean height of the (2r + 1) x (2r + 1) window around it, per texel of radius:
//   cavity = max(0, mean_window(H) - H) / r,   H in texel units (H = h depth width),
// the window read by the border rule (wrap, or the edge texel repeated). 0 on flat, sloped and
// convex ground; a bowl H = k (x^2 + y^2) gives 2 k (r + 1) / 3 at every texel.
//   sp.i[0]: r;  sp.p[0]: 1 / ((2r + 1)^2 r), the mean and the normalisation in one factor.
// Heights are taken relative to the texel's own, which keeps the float sum small.
__kernel void cavity_map(HbGrid g, __global const float* heights, HbSurfaceParams sp,
                         __global float* out) {
  const int col = get_global_id(0), row = get_global_id(1);
  if (col >= g.width || row >= g.height) return;
  const int r = sp.i[0];
  const float h0 = texel_height(g, heights, col, row);
  float sum = 0.0f;
  for (int dr = -r; dr <= r; ++dr)
    for (int dc = -r; dc <= r; ++dc) sum += texel_height(g, heights, col + dc, row + dr) - h0;
  out[row * g.width + col] = fmax(0.0f, sum * sp.p[0]);
}
