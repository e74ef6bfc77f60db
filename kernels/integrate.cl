// Closed-form slice integration, METHOD 4 (subtractive form): for one azimuth, the occluded
// part of the hemisphere lies between the tangent plane (theta1 = theta_N) and the horizon
// (theta2 = max(theta_N, theta_h)). Its integrals are accumulated per texel and subtracted from
// the unoccluded result in finalize.cl, so an unoccluded slice contributes exactly zero.
//
// Consistent quadrature (docs/numerics.md): beside the occluded part, each slice also adds the
// integrals of its whole front half (theta1 .. 90 degrees). finalize.cl shares the quadrature
// error of the whole hemisphere out in proportion to the occluded fraction, so a fully occluded
// texel goes to exactly 0 instead of to minus the quadrature error (ao was -2e-3 at D = 24 for
// a nearly vertical normal), while an unoccluded one stays exactly N / 1.
//
// Numerics (METHOD 8): every difference of the closed forms is factored through
// ds = s2 - s1 and dc = c1 - c2, so nothing cancels when theta1 ~ theta2; the factor
// 1 - (s1^2 + s1 s2 + s2^2)/3 of the cos^3 integral is rewritten in u_i = 1 -+ s_i (computed
// from c_i^2 / (1 +- s_i)) so it stays accurate near +-90 degrees; theta2 - theta1 comes from
// one atan2 of (sin, cos) of the difference, never from two acos/asin.

typedef struct {
  floatL cx, cy, cz;     // sum of (Mr cos phi, Mr sin phi, Mz) occluded: shadowed normal
  floatL fcx, fcy, fcz;  // the same over the whole front half of each slice
  floatL ao, fao;        // sum of A: occluded, whole front half
  floatL ux, uy, uz;     // sum of (Ur cos phi, Ur sin phi, Uz) occluded: uniform bent normal
  floatL fux, fuy, fuz;  // the same over the whole front half
  floatL r0, r1, r2;     // rnm: occluded part of each basis lobe (above z = 0)
  floatL sx, sy, sz;     // scene: band-weighted occluded (omega . N) omega (METHOD 9)
} SliceSums;             // planes in the accumulators: HB_ACC_*_PLANES (shared/hbake_params.h)

inline void slice_sums_clear(SliceSums* s) {
  s->cx = s->cy = s->cz = s->fcx = s->fcy = s->fcz = (floatL)(0.0f);
  s->ao = s->fao = (floatL)(0.0f);
  s->ux = s->uy = s->uz = s->fux = s->fuy = s->fuz = (floatL)(0.0f);
  s->r0 = s->r1 = s->r2 = (floatL)(0.0f);
  s->sx = s->sy = s->sz = (floatL)(0.0f);
}

// 1 - s accurately for s in [-1, 1] given c = sqrt(1 - s^2) >= 0.
inline floatL one_minus_sin(floatL s, floatL c) {
  return select(1.0f - s, c * c / (1.0f + s), s > 0.0f);
}

// atan2(y, x) for y >= 0 (a result in [0, pi]) from +, -, *, / only (Cephes atanf: relative
// error ~2e-7). The built-in atan2 rounds differently in vector and scalar code on PoCL, which
// made ao depend on the lane width in the last bit (docs/numerics.md, determinism).
inline floatL atan2_upper(floatL y, floatL x) {
  const floatL ax = fabs(x);
  const intL steep = y > ax;  // reduce to a ratio in [0, 1]
  const floatL z = select(y, ax, steep) / select(ax, y, steep);
  const intL mid = z > 0.41421356f;  // tan(pi/8): atan z = pi/4 + atan((z - 1)/(z + 1))
  const floatL v = select(z, (z - 1.0f) / (z + 1.0f), mid);
  const floatL v2 = v * v;
  floatL a = (((8.05374449538e-2f * v2 - 1.38776856032e-1f) * v2 + 1.99777106478e-1f) * v2 -
              3.33329491539e-1f) *
                 v2 * v +
             v;
  a = select(a, a + 0.78539816f, mid);
  a = select(a, 1.57079633f - a, steep);
  a = select(a, 3.14159265f - a, x < 0.0f);
  return select(a, (floatL)(0.0f), y == 0.0f & x >= 0.0f);
}

// The elementary integrals over theta in [theta1, theta2] (weight cos theta: d omega).
typedef struct {
  floatL p;   // int cos^3
  floatL q;   // int sin cos^2
  floatL tz;  // int sin^2 cos
  floatL uz;  // int sin cos
  floatL ur;  // int cos^2
} ThetaIntegrals;

inline ThetaIntegrals theta_integrals(floatL s1, floatL c1, floatL s2, floatL c2) {
  const floatL ds = s2 - s1, dc = c1 - c2;
  const floatL sin_d = s2 * c1 - c2 * s1;    // sin(theta2 - theta1) >= 0
  const floatL cos_sum = c1 * c2 - s1 * s2;  // cos(theta1 + theta2)
  const floatL dtheta = atan2_upper(sin_d, c1 * c2 + s1 * s2);
  // 1 - (s1^2 + s1 s2 + s2^2)/3 = u1 + u2 - (u1^2 + u1 u2 + u2^2)/3 with u = 1 - s
  // (or u = 1 + s, by symmetry, when the pair lies below the horizontal).
  const intL upper = (s1 + s2) >= 0.0f;
  const floatL u1 = select(one_minus_sin(-s1, c1), one_minus_sin(s1, c1), upper);
  const floatL u2 = select(one_minus_sin(-s2, c2), one_minus_sin(s2, c2), upper);
  ThetaIntegrals r;
  r.p = ds * (u1 + u2 - (u1 * u1 + u1 * u2 + u2 * u2) * (1.0f / 3.0f));
  r.q = dc * (c1 * c1 + c1 * c2 + c2 * c2) * (1.0f / 3.0f);
  r.tz = ds * (s1 * s1 + s1 * s2 + s2 * s2) * (1.0f / 3.0f);
  r.uz = ds * (s1 + s2) * 0.5f;
  r.ur = 0.5f * dtheta + 0.5f * cos_sum * sin_d;
  return r;
}

// atan2_upper for a scalar (y >= 0): the same polynomial, for per-azimuth constants.
inline float atan2_upper_scalar(float y, float x) {
  const float ax = fabs(x);
  const bool steep = y > ax;
  const float z = steep ? ax / y : y / ax;
  const bool mid = z > 0.41421356f;
  const float v = mid ? (z - 1.0f) / (z + 1.0f) : z;
  const float v2 = v * v;
  float t = (((8.05374449538e-2f * v2 - 1.38776856032e-1f) * v2 + 1.99777106478e-1f) * v2 -
             3.33329491539e-1f) *
                v2 * v +
            v;
  if (mid) t += 0.78539816f;
  if (steep) t = 1.57079633f - t;
  if (x < 0.0f) t = 3.14159265f - t;
  return y == 0.0f && x >= 0.0f ? 0.0f : t;
}

// Self-shadowed RNM (METHOD 5), one basis lobe b (b_z = 1/sqrt 3) with a = b_x cos phi +
// b_y sin phi in this azimuth: the lobe's cosine-weighted solid angle above z = 0 starts at
// theta_L = max(0, theta_b); the visible part starts at max(theta_L, theta2) with theta2 =
// max(theta_N, theta_h) ((s2, c2), and the angle itself, theta2). Returns the occluded part,
// the integral of (a cos + b_z sin) cos over [theta_L, max(theta_L, theta2)]: exactly 0 when
// nothing in the lobe is occluded (subtractive form; the whole lobe is a per-azimuth constant,
// summed on the host in double). finalize.cl: w = max(0, N.b) (1 - sum occluded / sum whole).
// theta_L depends on the azimuth only (scalar); the difference theta2 - theta_L of two angles
// (absolute error ~1e-7 rad) replaces an atan2 per lobe and texel.
inline floatL rnm_occluded(floatL s2, floatL c2, floatL theta2, float a) {
  const float r = sqrt(a * a + RNM_BZ * RNM_BZ);
  const float sb = -a / r;  // sin theta_b: where omega . b = 0 in this azimuth
  const float sl = fmax(sb, 0.0f), cl = sb > 0.0f ? RNM_BZ / r : 1.0f;
  const float theta_l = atan2_upper_scalar(sl, cl);
  const intL occluded = s2 > sl;
  // int cos^2 = (theta_u - theta_l)/2 + cos(theta_u + theta_l) sin(theta_u - theta_l)/2,
  // int sin cos = (s_u - s_l)(s_u + s_l)/2, with theta_u = theta2 where occluded.
  const floatL ur = 0.5f * (theta2 - theta_l) + 0.5f * (c2 * cl - s2 * sl) * (s2 * cl - c2 * sl);
  const floatL uz = 0.5f * (s2 - sl) * (s2 + sl);
  return select((floatL)(0.0f), fmax(a * ur + RNM_BZ * uz, 0.0f), occluded);
}

// One azimuth's occluded interval [theta1, theta2] = [theta_N, max(theta_N, theta_h)] as
// (sin, cos) pairs, and a = N . (cos phi, sin phi, 0). (nx, ny, nz): unit normal; slope:
// tan(theta_h) (-INFINITY when the search found no sample).
typedef struct {
  floatL a, s1, c1, s2, c2;
} SliceInterval;

inline SliceInterval slice_interval(floatL nx, floatL ny, floatL nz, floatL slope, float cos_phi,
                                    float sin_phi) {
  SliceInterval v;
  v.a = nx * cos_phi + ny * sin_phi;
  const floatL inv_r = 1.0f / sqrt(v.a * v.a + nz * nz);
  v.s1 = -v.a * inv_r;  // theta_N: where the tangent plane crosses
  v.c1 = nz * inv_r;
  // Occluded iff theta_h > theta_N  <=>  slope * c1 > s1 (c1 > 0 on a height field).
  const intL occluded = slope * v.c1 > v.s1;
  // (sin, cos) of atan(slope) without squaring a slope above 1: t * t overflows for slopes
  // over 1.8e19 (and +inf gave inf * 0 = NaN); through r = 1 / t they reach (1, 0) cleanly.
  const floatL t = select((floatL)(0.0f), slope, occluded);
  const intL steep = fabs(t) > 1.0f;
  const floatL r = select(t, 1.0f / t, steep);  // |r| <= 1
  const floatL inv_h = 1.0f / sqrt(1.0f + r * r);
  v.s2 = select(v.s1, select(r * inv_h, copysign(inv_h, t), steep), occluded);
  v.c2 = select(v.c1, select(inv_h, fabs(r) * inv_h, steep), occluded);
  return v;
}

// A of METHOD 4: the cosine-weighted solid angle of the slice's occluded interval,
// int (omega . N) cos(theta) d theta over [theta1, theta2] (>= 0; exactly 0 unoccluded).
inline floatL occluded_cosine(SliceInterval v, floatL nz) {
  const ThetaIntegrals o = theta_integrals(v.s1, v.c1, v.s2, v.c2);
  return fmax(v.a * o.ur + nz * o.uz, 0.0f);
}

// Adds one azimuth's occluded integrals (slice_interval's arguments); bands: this azimuth's
// HB_SCENE_BANDS scene bands (read only with HB_ACC_C_SCENE). `want`: HbGrid.accumulate, the
// same for every work-item of a launch (a uniform branch, no divergence).
inline void integrate_slice(SliceSums* sum, int want, floatL nx, floatL ny, floatL nz, floatL slope,
                            float cos_phi, float sin_phi, __global const HbSceneBand* bands) {
  const SliceInterval v = slice_interval(nx, ny, nz, slope, cos_phi, sin_phi);
  const floatL a = v.a, s1 = v.s1, c1 = v.c1, s2 = v.s2, c2 = v.c2;

  // Occluded part [theta1, theta2] and whole front half [theta1, 90 degrees].
  const ThetaIntegrals o = theta_integrals(s1, c1, s2, c2);
  const ThetaIntegrals f = theta_integrals(s1, c1, (floatL)(1.0f), (floatL)(0.0f));

  if (want & HB_ACC_C) {
    const floatL mr = a * o.p + nz * o.q, fmr = a * f.p + nz * f.q;
    sum->cx += mr * cos_phi;
    sum->cy += mr * sin_phi;
    sum->cz += a * o.q + nz * o.tz;
    sum->fcx += fmr * cos_phi;
    sum->fcy += fmr * sin_phi;
    sum->fcz += a * f.q + nz * f.tz;
  }
  if (want & HB_ACC_AO) {
    // 0 <= occluded <= whole holds exactly; rounding must not break it, because finalize's ratio
    // relies on it (float sums of termwise-ordered terms stay ordered).
    const floatL whole = fmax(a * f.ur + nz * f.uz, 0.0f);
    sum->fao += whole;
    sum->ao += clamp(a * o.ur + nz * o.uz, 0.0f, whole);
  }
  if (want & HB_ACC_BENT_UNIFORM) {
    sum->ux += o.ur * cos_phi;
    sum->uy += o.ur * sin_phi;
    sum->uz += o.uz;
    sum->fux += f.ur * cos_phi;
    sum->fuy += f.ur * sin_phi;
    sum->fuz += f.uz;
  }
  if (want & HB_ACC_C_SCENE) {
    // Scene-aware projection (METHOD 9): the occluded interval [theta1, theta2] cut to each of
    // this azimuth's elevation bands (comparing sines: every angle lies in [-90, 90] degrees),
    // weighted. Unoccluded, theta2 = theta1 and every cut is empty: exactly 0.
    for (int b = 0; b < HB_SCENE_BANDS; ++b) {
      const HbSceneBand band = bands[b];
      if (band.weight == 0.0f) break;
      const intL above = band.s0 > s1;
      const floatL sl = select(s1, (floatL)(band.s0), above);
      const floatL cl = select(c1, (floatL)(band.c0), above);
      const intL below = band.s1 < s2;
      const floatL sh0 = select(s2, (floatL)(band.s1), below);
      const floatL ch0 = select(c2, (floatL)(band.c1), below);
      const intL cut = sh0 > sl;
      const ThetaIntegrals i = theta_integrals(sl, cl, select(sl, sh0, cut), select(cl, ch0, cut));
      const floatL mr = a * i.p + nz * i.q;
      sum->sx += band.weight * (mr * cos_phi);
      sum->sy += band.weight * (mr * sin_phi);
      sum->sz += band.weight * (a * i.q + nz * i.tz);
    }
  }
  if (want & HB_ACC_RNM) {
    const floatL theta2 = copysign(atan2_upper(fabs(s2), c2), s2);
    sum->r0 += rnm_occluded(s2, c2, theta2, RNM_B0X * cos_phi);
    sum->r1 += rnm_occluded(s2, c2, theta2, RNM_B12X * cos_phi + RNM_B1Y * sin_phi);
    sum->r2 += rnm_occluded(s2, c2, theta2, RNM_B12X * cos_phi - RNM_B1Y * sin_phi);
  }
}

// Sums go to the accumulators once per group of HB_DIR_GROUP directions (and at the end): the
// host aligns direction batches to groups, so the float additions happen in the same order
// however a bake is chunked, and the maps are bit-identical (docs/numerics.md, determinism).
inline bool direction_group_ends(int k, int dir_end) {
  return (k + 1) % HB_DIR_GROUP == 0 || k + 1 == dir_end;
}

inline void add_planes(__global float* acc, int i, int plane, floatL v) {
  VSTOREL(VLOADL(acc + plane + i) + v, acc + plane + i);
}

// Adds a work-item's sums into the planar accumulators (read-modify-write once per launch).
inline void accumulate_sums(const SliceSums* sum, int want, int i, int plane, __global float* acc_c,
                            __global float* acc_ao, __global float* acc_bent,
                            __global float* acc_rnm, __global float* acc_scene) {
  if (want & HB_ACC_C) {
    add_planes(acc_c, i, 0, sum->cx);
    add_planes(acc_c, i, plane, sum->cy);
    add_planes(acc_c, i, 2 * plane, sum->cz);
    add_planes(acc_c, i, 3 * plane, sum->fcx);
    add_planes(acc_c, i, 4 * plane, sum->fcy);
    add_planes(acc_c, i, 5 * plane, sum->fcz);
  }
  if (want & HB_ACC_AO) {
    add_planes(acc_ao, i, 0, sum->ao);
    add_planes(acc_ao, i, plane, sum->fao);
  }
  if (want & HB_ACC_BENT_UNIFORM) {
    add_planes(acc_bent, i, 0, sum->ux);
    add_planes(acc_bent, i, plane, sum->uy);
    add_planes(acc_bent, i, 2 * plane, sum->uz);
    add_planes(acc_bent, i, 3 * plane, sum->fux);
    add_planes(acc_bent, i, 4 * plane, sum->fuy);
    add_planes(acc_bent, i, 5 * plane, sum->fuz);
  }
  if (want & HB_ACC_C_SCENE) {
    add_planes(acc_scene, i, 0, sum->sx);
    add_planes(acc_scene, i, plane, sum->sy);
    add_planes(acc_scene, i, 2 * plane, sum->sz);
  }
  if (want & HB_ACC_RNM) {
    add_planes(acc_rnm, i, 0, sum->r0);
    add_planes(acc_rnm, i, plane, sum->r1);
    add_planes(acc_rnm, i, 2 * plane, sum->r2);
  }
}
