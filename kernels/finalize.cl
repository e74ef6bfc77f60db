// Accumulated slice integrals -> maps (METHOD 4), written interleaved with dense rows.
// For each map X with exact unoccluded value X0 (N, 1, pi N), occluded sum Q and whole-front-half
// sum F (both quadratures over the same D azimuths):
//   X = X0 - k Q + w (k F - X0),   w = (N . Q) / (N . F)  (for ao: Q / F, so ao = 1 - Q / F)
// Unoccluded: Q = 0 exactly, so X = X0 bit for bit. Fully occluded: Q = F, so X = 0 instead of
// X0 - k F (minus the quadrature error of the whole hemisphere). In between, that error is
// shared out in proportion to the occluded fraction w (docs/numerics.md).
// Then bent_uniform = normalize(u), bent_cosine = normalize(c). normal_y "-Y" flips y here, at
// output only. A texel whose bent direction has no length (nothing visible at all) reports N.
// rnm (METHOD 5): w_i = max(0, N.b_i) (1 - O_i / F_i), O_i the occluded part of lobe i summed
// over the azimuths, F_i the whole lobe above z = 0 by the same sum (HbRnmFinalize): exactly
// max(0, N.b_i) where nothing is occluded (1/sqrt 3 on a flat texel), 0 where all is. "-Y"
// swaps w1 and w2: in the flipped frame Valve's b1 is this frame's b2.

inline float3 normalize_or(float3 v, float3 fallback) {
  const float len = length(v);
  return len > 0.0f ? v / len : fallback;
}

inline void store3(__global float* out, int i, float3 v, float y_sign) {
  out[3 * i] = v.x;
  out[3 * i + 1] = y_sign * v.y;
  out[3 * i + 2] = v.z;
}

inline float3 load3(__global const float* acc, int p, int plane) {
  return (float3)(acc[p], acc[p + plane], acc[p + 2 * plane]);
}

// occluded / whole, 0 when nothing is occluded (then whole may be anything, even 0).
inline float occluded_fraction(float occluded, float whole) {
  return occluded > 0.0f ? occluded / whole : 0.0f;
}

// X0 - k Q + w (k F - X0) with w measured along n.
inline float3 consistent(float3 x0, float k, float3 q, float3 f, float3 n) {
  const float w = occluded_fraction(dot(n, q), dot(n, f));
  return x0 - k * q + w * (k * f - x0);
}

// 1 - occluded / whole in [0, 1] (occluded >= 0 is summed in float, whole in double).
inline float rnm_visible(float occluded, float inv_whole) {
  return clamp(1.0f - occluded * inv_whole, 0.0f, 1.0f);
}

// Row-major 3x3 times a vector.
inline float3 mat3_apply(const float m[9], float3 v) {
  return (float3)(m[0] * v.x + m[1] * v.y + m[2] * v.z, m[3] * v.x + m[4] * v.y + m[5] * v.z,
                  m[6] * v.x + m[7] * v.y + m[8] * v.z);
}

// Arguments: the normals, the accumulators in the host's accumulator-table order (c, ao,
// bent_uniform, rnm, scene_c) and the scene bands (unused here: the integration kernels' tail),
// then one output per finalize map in map-table order (maps.cpp: normal, shadowed_normal, ao,
// bent_normal, rnm); g.outputs says which are written (the others are 1-element dummies).
// With a scene (HB_ACC_C_SCENE, METHOD 9): shadowed_normal = N - A (N - c) - C O, c the seed's
// shadowed normal as above, O the band-weighted occluded sums; unoccluded, c = N and O = 0, so
// it is N bit for bit. bent_normal (cosine) stays normalize(c): the mean visible direction of
// the whole hemisphere, whatever the scene.
__kernel void finalize_maps(HbGrid g, HbFinalize f, HbRnmFinalize rf, HbSceneFinalize sf,
                            __global const float* nx, __global const float* ny,
                            __global const float* nz, __global const float* acc_c,
                            __global const float* acc_ao, __global const float* acc_bent,
                            __global const float* acc_rnm, __global const float* acc_scene,
                            __global const HbSceneBand* scene_bands, __global float* out_normal,
                            __global float* out_c, __global float* out_ao, __global float* out_bent,
                            __global float* out_rnm) {
  (void)scene_bands;  // the integration kernels' shared argument tail; finalize needs no bands
  const int col = get_global_id(0), row = get_global_id(1);
  if (col >= g.width || row >= g.height) return;
  const int p = row * g.stride + col, plane = g.stride * g.height;
  const int o = row * g.width + col;
  const float3 n = (float3)(nx[p], ny[p], nz[p]);
  const int out = g.outputs;
  if (out & HB_OUT_NORMAL) store3(out_normal, o, n, f.y_sign);
  // Without the c integrals (no texel can shadow a light of the scene: planner no_shadow),
  // shadowed_normal is N.
  float3 c = n;
  if (g.accumulate & HB_ACC_C)
    c = consistent(n, f.c_scale, load3(acc_c, p, plane), load3(acc_c, p + 3 * plane, plane), n);
  if (out & HB_OUT_SHADOWED_NORMAL) {
    const float3 v =
        (g.accumulate & HB_ACC_C_SCENE)
            ? n - mat3_apply(sf.a, n - c) - mat3_apply(sf.c, load3(acc_scene, p, plane))
            : c;
    store3(out_c, o, v, f.y_sign);
  }
  if (out & HB_OUT_AO) out_ao[o] = 1.0f - occluded_fraction(acc_ao[p], acc_ao[p + plane]);
  if (out & HB_OUT_BENT_COSINE) store3(out_bent, o, normalize_or(c, n), f.y_sign);
  if (out & HB_OUT_BENT_UNIFORM) {
    const float3 u = consistent(M_PI_F * n, f.bent_scale, load3(acc_bent, p, plane),
                                load3(acc_bent, p + 3 * plane, plane), n);
    store3(out_bent, o, normalize_or(u, n), f.y_sign);
  }
  if (out & HB_OUT_RNM) {
    float3 w = (float3)(fmax(dot(n, (float3)(RNM_B0X, 0.0f, RNM_BZ)), 0.0f),
                        fmax(dot(n, (float3)(RNM_B12X, RNM_B1Y, RNM_BZ)), 0.0f),
                        fmax(dot(n, (float3)(RNM_B12X, -RNM_B1Y, RNM_BZ)), 0.0f));
    if (rf.shadowed)
      w *= (float3)(rnm_visible(acc_rnm[p], rf.inv_whole0),
                    rnm_visible(acc_rnm[p + plane], rf.inv_whole1),
                    rnm_visible(acc_rnm[p + 2 * plane], rf.inv_whole2));
    out_rnm[3 * o] = w.x;
    out_rnm[3 * o + 1] = f.y_sign > 0.0f ? w.y : w.z;
    out_rnm[3 * o + 2] = f.y_sign > 0.0f ? w.z : w.y;
  }
}
