// Closed-form slice integration, METHOD 4 (subtractive form): for one azimuth, the occluded
// part of the hemisphere lies between the tangent plane (theta1 = theta_N) and the horizon
// (theta2 = max(theta_N, theta_h)). Its integrals are accumulated per texel and subtracted from
// the unoccluded result in finalize.cl, so an unoccluded slice contributes exactly zero.
//
// Numerics (METHOD 8): every difference of the closed forms is factored through
// ds = s2 - s1 and dc = c1 - c2, so nothing cancels when theta1 ~ theta2; the factor
// 1 - (s1^2 + s1 s2 + s2^2)/3 of the cos^3 integral is rewritten in u_i = 1 -+ s_i (computed
// from c_i^2 / (1 +- s_i)) so it stays accurate near +-90 degrees; theta2 - theta1 comes from
// one atan2 of (sin, cos) of the difference, never from two acos/asin.

typedef struct {
  floatL cx, cy, cz;  // sum of (Mr cos phi, Mr sin phi, Mz): shadowed normal
  floatL ao;          // sum of A: ambient occlusion
  floatL ux, uy, uz;  // sum of (Ur cos phi, Ur sin phi, Uz): uniform bent normal
} SliceSums;

inline void slice_sums_clear(SliceSums* s) {
  s->cx = s->cy = s->cz = s->ao = s->ux = s->uy = s->uz = (floatL)(0.0f);
}

// 1 - s accurately for s in [-1, 1] given c = sqrt(1 - s^2) >= 0.
inline floatL one_minus_sin(floatL s, floatL c) {
  return select(1.0f - s, c * c / (1.0f + s), s > 0.0f);
}

// Adds one azimuth's occluded integrals. (nx, ny, nz): unit normal; slope: tan(theta_h)
// (-INFINITY when the search found no sample); (cos_phi, sin_phi): the azimuth.
inline void integrate_slice(SliceSums* sum, floatL nx, floatL ny, floatL nz, floatL slope,
                            float cos_phi, float sin_phi) {
  const floatL a = nx * cos_phi + ny * sin_phi;
  const floatL inv_r = 1.0f / sqrt(a * a + nz * nz);
  const floatL s1 = -a * inv_r, c1 = nz * inv_r;  // theta_N: where the tangent plane crosses

  // Occluded iff theta_h > theta_N  <=>  slope * c1 > s1 (c1 > 0 on a height field).
  const intL occluded = slope * c1 > s1;
  const floatL t = select((floatL)(0.0f), slope, occluded);
  const floatL inv_h = 1.0f / sqrt(1.0f + t * t);
  const floatL s2 = select(s1, t * inv_h, occluded);
  const floatL c2 = select(c1, inv_h, occluded);

  const floatL ds = s2 - s1, dc = c1 - c2;
  const floatL sin_d = s2 * c1 - c2 * s1;    // sin(theta2 - theta1) >= 0
  const floatL cos_sum = c1 * c2 - s1 * s2;  // cos(theta1 + theta2)
  const floatL dtheta = atan2(sin_d, c1 * c2 + s1 * s2);

  // 1 - (s1^2 + s1 s2 + s2^2)/3 = u1 + u2 - (u1^2 + u1 u2 + u2^2)/3 with u = 1 - s
  // (or u = 1 + s, by symmetry, when the pair lies below the horizontal).
  const intL upper = (s1 + s2) >= 0.0f;
  const floatL u1 = select(one_minus_sin(-s1, c1), one_minus_sin(s1, c1), upper);
  const floatL u2 = select(one_minus_sin(-s2, c2), one_minus_sin(s2, c2), upper);
  const floatL p = ds * (u1 + u2 - (u1 * u1 + u1 * u2 + u2 * u2) * (1.0f / 3.0f));  // int cos^3
  const floatL q = dc * (c1 * c1 + c1 * c2 + c2 * c2) * (1.0f / 3.0f);              // int sin cos^2
  const floatL tz = ds * (s1 * s1 + s1 * s2 + s2 * s2) * (1.0f / 3.0f);             // int sin^2 cos
  const floatL uz = ds * (s1 + s2) * 0.5f;                                          // int sin cos
  const floatL ur = 0.5f * dtheta + 0.5f * cos_sum * sin_d;                         // int cos^2

#ifdef WANT_C
  const floatL mr = a * p + nz * q;
  sum->cx += mr * cos_phi;
  sum->cy += mr * sin_phi;
  sum->cz += a * q + nz * tz;
#endif
#ifdef WANT_AO
  sum->ao += a * ur + nz * uz;
#endif
#ifdef WANT_BENT_UNIFORM
  sum->ux += ur * cos_phi;
  sum->uy += ur * sin_phi;
  sum->uz += uz;
#endif
}

// Adds a work-item's sums into the planar accumulators (read-modify-write once per launch).
inline void accumulate_sums(const SliceSums* sum, int i, int plane, __global float* acc_c,
                            __global float* acc_ao, __global float* acc_bent) {
#ifdef WANT_C
  VSTOREL(VLOADL(acc_c + i) + sum->cx, acc_c + i);
  VSTOREL(VLOADL(acc_c + plane + i) + sum->cy, acc_c + plane + i);
  VSTOREL(VLOADL(acc_c + 2 * plane + i) + sum->cz, acc_c + 2 * plane + i);
#endif
#ifdef WANT_AO
  VSTOREL(VLOADL(acc_ao + i) + sum->ao, acc_ao + i);
#endif
#ifdef WANT_BENT_UNIFORM
  VSTOREL(VLOADL(acc_bent + i) + sum->ux, acc_bent + i);
  VSTOREL(VLOADL(acc_bent + plane + i) + sum->uy, acc_bent + plane + i);
  VSTOREL(VLOADL(acc_bent + 2 * plane + i) + sum->uz, acc_bent + 2 * plane + i);
#endif
}
