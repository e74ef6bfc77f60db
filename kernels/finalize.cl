// Accumulated slice integrals -> maps (METHOD 4), written interleaved with dense rows:
//   c = N - c_scale * sum(M),  ao = 1 - ao_scale * sum(A),
//   bent_uniform = normalize(pi N - bent_scale * sum(U)),  bent_cosine = normalize(c).
// normal_y "-Y" flips y here, at output only. A texel whose bent direction has no length
// (nothing visible at all) reports N, the only direction the definition leaves meaningful.

inline float3 normalize_or(float3 v, float3 fallback) {
  const float len = length(v);
  return len > 0.0f ? v / len : fallback;
}

inline void store3(__global float* out, int i, float3 v, float y_sign) {
  out[3 * i] = v.x;
  out[3 * i + 1] = y_sign * v.y;
  out[3 * i + 2] = v.z;
}

__kernel void finalize_maps(HbGrid g, HbFinalize f, __global const float* nx,
                            __global const float* ny, __global const float* nz,
                            __global const float* acc_c, __global const float* acc_ao,
                            __global const float* acc_bent, __global float* out_normal,
                            __global float* out_c, __global float* out_ao,
                            __global float* out_bent) {
  const int col = get_global_id(0), row = get_global_id(1);
  if (col >= g.width || row >= g.height) return;
  const int p = row * g.stride + col, plane = g.stride * g.height;
  const int o = row * g.width + col;
  const float3 n = (float3)(nx[p], ny[p], nz[p]);
#ifdef OUT_NORMAL
  store3(out_normal, o, n, f.y_sign);
#endif
#ifdef WANT_C
  const float3 c = n - f.c_scale * (float3)(acc_c[p], acc_c[p + plane], acc_c[p + 2 * plane]);
#endif
#ifdef OUT_SHADOWED_NORMAL
  store3(out_c, o, c, f.y_sign);
#endif
#ifdef OUT_AO
  out_ao[o] = 1.0f - f.ao_scale * acc_ao[p];
#endif
#ifdef OUT_BENT_COSINE
  store3(out_bent, o, normalize_or(c, n), f.y_sign);
#endif
#ifdef OUT_BENT_UNIFORM
  const float3 u = M_PI_F * n - f.bent_scale * (float3)(acc_bent[p], acc_bent[p + plane],
                                                        acc_bent[p + 2 * plane]);
  store3(out_bent, o, normalize_or(u, n), f.y_sign);
#endif
}
