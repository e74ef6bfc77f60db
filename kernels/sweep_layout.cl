// Where the sweep's line samples live and how texels read them (used by horizon_sweep.cl and
// sweep_integrate.cl, which must agree bit for bit on both).
//
// In the walk frame B (horizon_sweep.cl), line j crosses B-row r at B-column j + s r. All lines
// share the fraction f = frac(s r) at a given row, so the samples of one row sit at
// slot + f for consecutive integers `slot`: a texel at B-column p lies between the line samples
// in slots p - 1 (at p - 1 + f) and p (at p + f). A sample exactly on a texel has f = 0.

// Texels: how far outside the map (clamp) a line sample still counts as on its border.
#define SWEEP_SLACK 1e-3f

// f and the integer part of s * r, computed identically wherever they are needed.
inline float sweep_fraction(float line_slope, float r, float* whole) {
  const float base = line_slope * r;
  *whole = floor(base);
  return base - *whole;
}

// clamp: whether the sample in `slot` (position slot + f across n texels) is on the map. Lane
// types throughout (OpenCL's vector logic gives -1/0 per lane, scalar logic 1/0: select takes
// both).
#if LANES == 1
#define SWEEP_INTL(x) convert_int(x)
#else
#define SWEEP_INTL(x) HB_CAT(convert_int, LANES)(x)
#endif
inline intL sweep_slot_inside(intL slot, floatL f, int n) {
  const intL lo = slot >= 0 || (slot == -1 && f >= 1.0f - SWEEP_SLACK);
  const intL hi = slot <= n - 2 || (slot == n - 1 && f <= SWEEP_SLACK);
  return lo && hi;
}

// Index of slot (col, row) in a slot plane of the map's frame (guard row and column in front).
inline int slot_index(HbSlotLayout s, int col, int row) {
  return (row + 1) * s.stride + col + 1;
}

// How a texel between two lines takes its horizon (measured in docs/accuracy.md):
//   0 centre: the nearest line's slope;  1: the two lines' slopes interpolated linearly;
//   2: the nearest line's horizon point, seen from the texel itself (its own height and
//      distance);  3: both lines' horizon points seen from the texel, interpolated.
#ifndef SWEEP_SAMPLING
#define SWEEP_SAMPLING 3
#endif

// A texel's slope from the lines on either side, weights 1 - f (cur) and f (prev). A line
// that is off the map (clamp) or found no sample (-INFINITY) gives way to the other one; both
// missing: -INFINITY.
inline floatL sweep_pick(floatL prev, floatL cur, floatL f, intL prev_ok, intL cur_ok) {
  prev_ok = prev_ok && prev > -INFINITY;
  cur_ok = cur_ok && cur > -INFINITY;
  floatL r = select((floatL)(-INFINITY), prev, prev_ok);
  r = select(r, cur, cur_ok && (f < 0.5f || !prev_ok));
#if SWEEP_SAMPLING == 1 || SWEEP_SAMPLING == 3
  r = select(r, cur + f * (prev - cur), prev_ok && cur_ok);
#endif
  return r;
}

// The heights around LANES texels (col0.., row) that every direction reads: the texels, their
// left and right neighbours (the guard columns hold the border rule's values) and the rows above
// and below (wrapped or clamped). Loaded once per work-item, not once per direction.
typedef struct {
  floatL texel, left, right, up, down;
} SweepTexel;

inline SweepTexel sweep_texel(HbGrid g, __global const float* heights, int col0, int row) {
  __global const float* hrow = heights + row * g.padded_stride + g.guard + col0;
  int up = row - 1, down = row + 1;
  if (g.wrap) {
    up = wrap_index(up, g.height);
    down = wrap_index(down, g.height);
  } else {
    up = max(up, 0);
    down = min(down, g.height - 1);
  }
  SweepTexel t;
  t.texel = VLOADL(hrow);
  t.left = VLOADL(hrow - 1);
  t.right = VLOADL(hrow + 1);
  t.up = VLOADL(heights + up * g.padded_stride + g.guard + col0);
  t.down = VLOADL(heights + down * g.padded_stride + g.guard + col0);
  return t;
}

// tan(theta_h) for LANES texels (col0.., row) of one direction from its slot planes (horizon
// point height, then its distance along the line) and the texels' heights (sweep_texel).
// One function on purpose: helpers would pass f, the masks and the slopes through private memory.
inline floatL sweep_texel_slope(HbGrid g, HbSweepDirection d, HbSlotLayout s,
                                __global const float* slots, const SweepTexel* t, int col0,
                                int row) {
  const intL all = (intL)(-1);
  floatL f;
#if SWEEP_SAMPLING < 2
  floatL prev_line, cur_line;  // the texel's height carried to each line (sampling 0 and 1)
#endif
  intL prev_ok = all, cur_ok = all;
  int i_cur, i_prev;
  const floatL h_texel = t->texel;
  if (!d.transposed) {
    // Lines run down the rows; texel (c, row) lies between slots (c - 1, row) and (c, row).
    float whole;
    f = (floatL)(sweep_fraction(d.line_slope, (float)row, &whole));
    i_cur = slot_index(s, col0, row);
    i_prev = slot_index(s, col0 - 1, row);
#if SWEEP_SAMPLING < 2
    prev_line = t->left + f * (h_texel - t->left);
    cur_line = h_texel + f * (t->right - h_texel);
#endif
    if (!g.wrap) {
      const intL c = (intL)(col0) + SWEEP_INTL(LANE_IOTA);
      cur_ok = sweep_slot_inside(c, f, g.width);
      prev_ok = sweep_slot_inside(c - 1, f, g.width);
    }
  } else {
    // Lines run along the columns; texel (c, row) lies between slots (c, row - 1) and (c, row),
    // with the fraction of column c (the same product as in horizon_sweep.cl, lane by lane).
    const floatL base = d.line_slope * ((float)col0 + LANE_IOTA);
    f = base - floor(base);
    i_cur = slot_index(s, col0, row);
    i_prev = slot_index(s, col0, row - 1);
#if SWEEP_SAMPLING < 2
    prev_line = t->up + f * (h_texel - t->up);
    cur_line = h_texel + f * (t->down - h_texel);
#endif
    if (!g.wrap) {
      cur_ok = sweep_slot_inside((intL)(row), f, g.height);
      prev_ok = sweep_slot_inside((intL)(row - 1), f, g.height);
    }
  }
  const floatL top_prev = VLOADL(slots + i_prev), top_cur = VLOADL(slots + i_cur);
  const floatL dist_prev = VLOADL(slots + s.plane + i_prev);
  const floatL dist_cur = VLOADL(slots + s.plane + i_cur);
#if SWEEP_SAMPLING >= 2
  // The horizon point seen from the texel. Relative to the texel it lies at offset + D d,
  // where the line sample's offset is f (or f - 1) texels across the lines. Its along part
  // lengthens the distance; its part across the azimuth, b, moves the point sideways, which on
  // a slope changes its height by g_perp b (g_perp: the height gradient across the azimuth,
  // central differences): removed, so a tilted plane is exact.
  float ex, ey;  // the across-lines unit step in the tangent frame (+y up the image)
  const floatL gx = 0.5f * (t->right - t->left);
  const floatL gy = 0.5f * (t->up - t->down);  // +y is up: toward row - 1
  if (!d.transposed) {
    ex = 1.0f;
    ey = 0.0f;
  } else {
    ex = 0.0f;
    ey = -1.0f;
  }
  const float along = ex * d.cos_phi + ey * d.sin_phi;
  const float side = -ex * d.sin_phi + ey * d.cos_phi;
  const floatL g_perp = -gx * d.sin_phi + gy * d.cos_phi;
  const floatL prev =
      (top_prev - h_texel - g_perp * ((f - 1.0f) * side)) / (dist_prev + (f - 1.0f) * along);
  const floatL cur = (top_cur - h_texel - g_perp * (f * side)) / (dist_cur + f * along);
#else
  const floatL prev = (top_prev - prev_line) / dist_prev;
  const floatL cur = (top_cur - cur_line) / dist_cur;
#endif
  floatL slope = sweep_pick(prev, cur, f, prev_ok, cur_ok);
  if (g.wrap) slope = fmax(slope, 0.0f);  // unlimited range: theta_h >= 0 (METHOD 3)
  if (!g.wrap) {
    // clamp: a texel whose own ray leaves the map before one step has no sample, whatever the
    // lines beside it (they may run on inside the map for a while).
    const float dcol = d.cos_phi, drow = -d.sin_phi;
    const floatL c = (float)col0 + LANE_IOTA;
    floatL t_exit = (floatL)(INFINITY);
    if (dcol > 1e-6f) t_exit = fmin(t_exit, ((float)(g.width - 1) - c) / dcol);
    if (dcol < -1e-6f) t_exit = fmin(t_exit, c / -dcol);
    if (drow > 1e-6f) t_exit = fmin(t_exit, (float)(g.height - 1 - row) / drow);
    if (drow < -1e-6f) t_exit = fmin(t_exit, (float)row / -drow);
    slope = select(slope, (floatL)(-INFINITY), t_exit < 1.0f - SWEEP_SLACK);
  }
#ifndef SWEEP_NO_DERIVATIVE
  {
    // The surface right at the texel: the supremum of METHOD 3 includes t -> 0+, where the
    // slope is the directional derivative of the bilinear patch ahead (at its corner the
    // twist term vanishes). The line samples, one step apart, miss it.
    const float dcol = d.cos_phi, drow = -d.sin_phi;
    const int sc = dcol > 0.0f ? 1 : -1;
    const int r1 = row + (drow > 0.0f ? 1 : -1);
    intL ok = all;
    if (!g.wrap) {
      const intL c1 = (intL)(col0 + sc) + SWEEP_INTL(LANE_IOTA);
      if (dcol != 0.0f) ok = c1 >= 0 && c1 < g.width;
      if (drow != 0.0f && (r1 < 0 || r1 >= g.height)) ok = (intL)(0);
    }
    // Row r1 is the row below (drow > 0: down the image is +row) or above, wrapped or clamped
    // as sweep_texel read them.
    const floatL h_side = sc > 0 ? t->right : t->left;
    const floatL h_vert = drow > 0.0f ? t->down : t->up;
    const floatL deriv = fabs(dcol) * (h_side - h_texel) + fabs(drow) * (h_vert - h_texel);
    slope = select(slope, fmax(slope, deriv), ok);
  }
#endif
  return slope;
}
