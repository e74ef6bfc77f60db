// Interreflection, one bounce per pass (METHOD 7). Light reaching an occluded direction of slice
// k comes from the surface point that direction meets; with albedo rho there that point
// re-emits (rho / pi) L . c_q, so
//   c_p <- c_p^0 + sum_k A_k rho(q_k) c(q_k) / sum_k W_k,
// A_k the cosine-weighted occluded solid angle of the slice (METHOD 4) and W_k that of its whole
// front half: the same consistent quadrature as finalize.cl's ao (sum_k A_k / sum_k W_k is
// exactly 1 - ao, so with rho = 1 and a white surround ao reaches 1, never more). c(q) is the
// previous bounce's map sampled bilinearly. ao's irradiance under a uniform sky gathers
// likewise, ao(q) in place of c(q).
//
// q_k (docs/method.md, "Interreflection"): the point the slice's middle occluded direction
// meets, elevation (theta1 + theta2) / 2 of the occluded interval [theta_N, max(theta_N,
// theta_h)], found by the march (march_reach: the first sample that reaches its slope). METHOD
// 7's horizon point itself (the far end of the interval) is the point of the highest direction
// only; on a 45-degree V-groove it put the light of the whole wall at its rim and
// overestimated the bounce by 45 %; the middle direction's point is within the Monte-Carlo
// check of every case in tests/bounce_test.cpp.
//
// bounce_gather adds the sums of a range of directions into `acc` (planar, stride g.stride:
// c x, y, z in the tangent frame, ao, then sum W); bounce_apply writes base + acc / sum W.

// Bilinear sample of an interleaved map (`channels` floats per texel, dense rows) at texel
// coordinates (x, y) with the border rule: wrap modulo the size, clamp to the edge.
inline float sample_map(HbGrid g, __global const float* map, int channels, int channel, float x,
                        float y) {
  const float fx = floor(x), fy = floor(y);
  const float wx = x - fx, wy = y - fy;
  int x0 = (int)fx, y0 = (int)fy, x1 = x0 + 1, y1 = y0 + 1;
  if (g.wrap) {
    x0 = wrap_index(x0, g.width);
    x1 = wrap_index(x1, g.width);
    y0 = wrap_index(y0, g.height);
    y1 = wrap_index(y1, g.height);
  } else {
    x0 = clamp(x0, 0, g.width - 1);
    x1 = clamp(x1, 0, g.width - 1);
    y0 = clamp(y0, 0, g.height - 1);
    y1 = clamp(y1, 0, g.height - 1);
  }
  const float a = map[(y0 * g.width + x0) * channels + channel];
  const float b = map[(y0 * g.width + x1) * channels + channel];
  const float c = map[(y1 * g.width + x0) * channels + channel];
  const float d = map[(y1 * g.width + x1) * channels + channel];
  const float top = a + wx * (b - a), bottom = c + wx * (d - c);
  return top + wy * (bottom - top);
}

__kernel void bounce_gather(HbGrid g, HbMarchChunk chunk, __global const HbDirection* dirs,
                            __global const float* heights, __global const float* nx,
                            __global const float* ny, __global const float* nz, HbBounce b,
                            __global const float* c_prev, __global const float* ao_prev,
                            __global const float* albedo, __global float* acc) {
  const int col0 = get_global_id(0) * LANES;
  const int row = chunk.row_begin + (int)get_global_id(1);
  if (row >= g.height || col0 >= g.stride) return;  // launches round up to whole groups
  const int i = row * g.stride + col0;
  const floatL h0 = VLOADL(heights + row * g.padded_stride + g.guard + col0);
  const floatL n_x = VLOADL(nx + i), n_y = VLOADL(ny + i), n_z = VLOADL(nz + i);
  float sum[4][LANES];
  for (int j = 0; j < 4; ++j)
    for (int l = 0; l < LANES; ++l) sum[j][l] = 0.0f;
  float whole[LANES];
  for (int l = 0; l < LANES; ++l) whole[l] = 0.0f;
  for (int k = chunk.dir_begin; k < chunk.dir_end; ++k) {
    const HbDirection d = dirs[k];
    floatL t_h;
    const floatL slope = march_horizon(g, heights, col0, row, h0, d, chunk.steps,
                                       chunk.start_at_zero, (floatL)(INFINITY), &t_h);
    const SliceInterval v = slice_interval(n_x, n_y, n_z, slope, d.cos_phi, d.sin_phi);
    const floatL weight = occluded_cosine(v, n_z);
    const ThetaIntegrals f = theta_integrals(v.s1, v.c1, (floatL)(1.0f), (floatL)(0.0f));
    const floatL front = fmax(v.a * f.ur + n_z * f.uz, 0.0f);
    // tan of the middle of [theta1, theta2]: the bisector of the two unit vectors.
    const floatL target = (v.s1 + v.s2) / (v.c1 + v.c2);
    const floatL t =
        march_reach(g, heights, col0, row, h0, d, chunk.steps, target, !(weight > 0.0f), t_h);
    float ws[LANES], ts[LANES], fs[LANES];
    VSTOREL(weight, ws);
    VSTOREL(t, ts);
    VSTOREL(front, fs);
    for (int l = 0; l < LANES; ++l) {
      whole[l] += fs[l];
      if (!(ws[l] > 0.0f) || col0 + l >= g.width) continue;
      // q = p + t d; +y is up the image, so the row goes the other way.
      const float x = (float)(col0 + l) + ts[l] * d.cos_phi;
      const float y = (float)row - ts[l] * d.sin_phi;
      const float rho = b.albedo_map ? sample_map(g, albedo, 1, 0, x, y) : b.albedo;
      const float w = ws[l] * rho;
      if (b.want_c) {
        sum[0][l] += w * sample_map(g, c_prev, 3, 0, x, y);
        sum[1][l] += w * b.y_sign * sample_map(g, c_prev, 3, 1, x, y);
        sum[2][l] += w * sample_map(g, c_prev, 3, 2, x, y);
      }
      if (b.want_ao) sum[3][l] += w * sample_map(g, ao_prev, 1, 0, x, y);
    }
  }
  const int plane = g.stride * g.height;
  for (int l = 0; l < LANES; ++l) {
    for (int j = 0; j < 4; ++j) acc[j * plane + i + l] += sum[j][l];
    acc[4 * plane + i + l] += whole[l];
  }
}

// out = base + acc / sum W, for the maps the bounce applies to (the stored y sign kept).
__kernel void bounce_apply(HbGrid g, HbBounce b, __global const float* nx, __global const float* ny,
                           __global const float* nz, __global const float* acc,
                           __global const float* c_base, __global const float* ao_base,
                           __global float* c_out, __global float* ao_out) {
  const int col = get_global_id(0), row = get_global_id(1);
  if (col >= g.width || row >= g.height) return;
  const int p = row * g.stride + col, plane = g.stride * g.height;
  const int o = row * g.width + col;
  const float whole = acc[p + 4 * plane];
  const float k = whole > 0.0f ? 1.0f / whole : 0.0f;
  // ao <= 1 (a white surround gives at most the unoccluded light) and, for the seed's
  // projection, c . N >= 0 (the projection of a response that is never negative) hold for the
  // true response. The bounce's sums take each occluder's response as linear in L, which breaks
  // c . N >= 0 on steep facing walls, and the gather's horizons may differ from the bake's by a
  // step, so the result is held to those bounds: a negative part along N is removed. |c| is
  // not bounded by 1 with bounce light (an occluder lit from below the texel's horizon adds
  // light its own normal never saw; docs/method.md), and a scene fit is left as it is.
  if (b.want_c) {
    // In the tangent frame (the stored y carries y_sign).
    float3 c = (float3)(c_base[3 * o], b.y_sign * c_base[3 * o + 1], c_base[3 * o + 2]) +
               k * (float3)(acc[p], acc[p + plane], acc[p + 2 * plane]);
    if (b.cap_c) {
      const float3 n = (float3)(nx[p], ny[p], nz[p]);
      const float along = dot(c, n);
      if (along < 0.0f) c -= along * n;
    }
    c_out[3 * o] = c.x;
    c_out[3 * o + 1] = b.y_sign * c.y;
    c_out[3 * o + 2] = c.z;
  }
  if (b.want_ao) ao_out[o] = fmin(ao_base[o] + k * acc[p + 3 * plane], 1.0f);
}
