// Horizon by march (METHOD 3): along azimuth d, sample the bilinear surface at t_1 < t_2 < ...
// (first step <= 1 texel, growing geometrically to the search radius) and keep the highest slope
// (H(p + t d) - H(p)) / t. Exact early exit: no sample beyond t can have a slope above
// (h_max - H(p)) / t, so a lane is done once that bound is <= its best slope. With a scene whose
// lights all stand above search_slope (METHOD 9), once it is <= that too: the result is then
// exact wherever the horizon rises above the lowest light, and a lower bound elsewhere.
//
// LANES adjacent texels of one row march together: their samples sit at the same fractional
// position, so one set of bilinear weights serves all lanes and the four corner loads are
// contiguous vectors (the guard columns keep them in bounds).

// Texels: how far outside the map (clamp) a sample still counts as on its border.
#define BORDER_SLACK 1e-3f

// The bilinear surface at offset (ox, oy) texels from texel (col0 + lane, row), per lane, into
// *h; *valid: the lanes whose sample lies on the map. False once the ray has left the map for
// every lane (clamp): it never returns.
inline bool march_sample(HbGrid g, __global const float* heights, int col0, int row, float ox,
                         float oy, floatL* h, intL* valid) {
  // The offset along the ray alone decides the bilinear weights, never col0 or the lane:
  // every texel (any lane width, any position, across wrap seams) samples its own ray at
  // bit-identical fractions (docs/numerics.md, determinism).
  const float fox = floor(ox), foy = floor(oy);
  const float wx = ox - fox, wy = oy - foy;
  const float y = (float)row + oy;
  int ix = col0 + (int)fox, iy = row + (int)foy, iy1;
  if (g.wrap) {
    ix = wrap_index(ix, g.width);
    iy = wrap_index(iy, g.height);
    iy1 = iy + 1 == g.height ? 0 : iy + 1;
    *valid = (intL)(-1);
  } else {
    // The ray moves monotonically: once it has left the map it never returns. The schedule
    // ends exactly on the border, so samples land on it systematically; BORDER_SLACK keeps
    // them inside whatever the rounding of the position.
    if (y < -BORDER_SLACK || y > (float)(g.height - 1) + BORDER_SLACK) return false;
    const floatL xl = ((float)col0 + LANE_IOTA) + ox;  // as a scalar lane rounds it
    *valid = (xl >= -BORDER_SLACK) & (xl <= (float)(g.width - 1) + BORDER_SLACK);
    if (!ANYL(*valid)) return false;
    iy1 = clamp(iy + 1, 0, g.height - 1);
    iy = clamp(iy, 0, g.height - 1);  // guard columns hold the edge value likewise
  }
  __global const float* r0 = heights + iy * g.padded_stride + g.guard + ix;
  __global const float* r1 = heights + iy1 * g.padded_stride + g.guard + ix;
  const floatL a0 = VLOADL(r0), a1 = VLOADL(r0 + 1);
  const floatL b0 = VLOADL(r1), b1 = VLOADL(r1 + 1);
  const floatL top = a0 + wx * (a1 - a0);
  const floatL bottom = b0 + wx * (b1 - b0);
  *h = top + wy * (bottom - top);
  return true;
}

// Returns tan(theta_h) per lane; -INFINITY where no sample lies inside the map (clamp).
// *where: the distance t (texels) of the sample that gave it, the horizon point q = p + t d
// (0 where the slope is the start value: no sample rose above it). limit: per lane, the
// distance beyond which nothing can rise above search_slope (METHOD 9 bounded search, the
// max-pyramid bound of search_bound.hpp; INFINITY: none).
inline floatL march_horizon(HbGrid g, __global const float* heights, int col0, int row, floatL h0,
                            HbDirection d, int steps, int start_at_zero, floatL limit,
                            floatL* where) {
  floatL best = start_at_zero ? (floatL)(0.0f) : (floatL)(-INFINITY);
  floatL at = (floatL)(0.0f);
  const floatL bound_num = g.h_max - h0;
  const float dcol = d.cos_phi, drow = -d.sin_phi;  // +y is up the image
  float t = 0.0f, step = d.first_step;
  for (int i = 0; i < steps; ++i) {
    t += step;
    step *= d.growth;
    floatL h;
    intL valid;
    if (!march_sample(g, heights, col0, row, t * dcol, t * drow, &h, &valid)) break;
    const float inv_t = 1.0f / t;
    const floatL slope = select((floatL)(-INFINITY), (h - h0) * inv_t, valid);
    at = select(at, (floatL)(t), slope > best);
    best = fmax(best, slope);
    if (!ANYL((bound_num * inv_t > fmax(best, g.search_slope)) & ((floatL)(t) < limit))) break;
  }
  *where = at;
  return best;
}

// Where a ray leaving p at elevation atan(target) first meets the surface, per lane: the first
// sample of the same schedule whose height reaches the ray, the crossing interpolated linearly
// from the sample before (p itself, where the ray starts on the surface, for the first). Lanes
// already `done` give 0; a lane whose ray does not meet the surface gives `fallback`.
inline floatL march_reach(HbGrid g, __global const float* heights, int col0, int row, floatL h0,
                          HbDirection d, int steps, floatL target, intL done, floatL fallback) {
  floatL at = select(fallback, (floatL)(0.0f), done);
  floatL f_prev = (floatL)(0.0f);  // surface minus ray at the previous sample
  const float dcol = d.cos_phi, drow = -d.sin_phi;
  float t_prev = 0.0f, t = 0.0f, step = d.first_step;
  for (int i = 0; i < steps && !ALLL(done); ++i) {
    t += step;
    step *= d.growth;
    floatL h;
    intL valid;
    if (!march_sample(g, heights, col0, row, t * dcol, t * drow, &h, &valid)) break;
    const floatL f = (h - h0) - target * t;
    const intL reached = valid & (f >= 0.0f) & ~done;
    const floatL cross =
        select((floatL)(t_prev), t_prev + (t - t_prev) * f_prev / (f_prev - f), f_prev < 0.0f);
    at = select(at, cross, reached);
    done |= reached;
    f_prev = f;
    t_prev = t;
  }
  return at;
}

// tan(theta_h) alone (the distance is not kept).
inline floatL march_slope(HbGrid g, __global const float* heights, int col0, int row, floatL h0,
                          HbDirection d, int steps, int start_at_zero) {
  floatL unused;
  return march_horizon(g, heights, col0, row, h0, d, steps, start_at_zero, (floatL)(INFINITY),
                       &unused);
}

// Horizon map: sin(theta_h) for directions [dir_begin, dir_end) of the horizon-map set, written
// interleaved (out_channels per texel, dense width) at channel k.
__kernel void march_horizon_map(HbGrid g, HbMarchChunk chunk, __global const HbDirection* dirs,
                                __global const float* heights, __global float* out) {
  const int col0 = get_global_id(0) * LANES;
  const int row = chunk.row_begin + (int)get_global_id(1);
  if (row >= g.height || col0 >= g.stride) return;  // launches round up to whole groups
  const floatL h0 = VLOADL(heights + row * g.padded_stride + g.guard + col0);
  for (int k = chunk.dir_begin; k < chunk.dir_end; ++k) {
    const floatL slope =
        march_slope(g, heights, col0, row, h0, dirs[k], chunk.steps, chunk.start_at_zero);
    // sin(atan(slope)) from the slope itself; no sample -> -1 (theta_h = -90 degrees).
    const floatL s = select((floatL)(-1.0f), slope / sqrt(1.0f + slope * slope), slope > -INFINITY);
#if LANES == 1
    if (col0 < g.width) out[(row * g.width + col0) * chunk.out_channels + k] = s;
#else
    float lanes[LANES];
    VSTOREL(s, lanes);
    for (int l = 0; l < LANES; ++l)
      if (col0 + l < g.width) out[(row * g.width + col0 + l) * chunk.out_channels + k] = lanes[l];
#endif
  }
}
