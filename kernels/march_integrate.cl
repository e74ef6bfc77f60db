// Fused visibility + integration: for a band of rows and a range of directions, march each
// direction and integrate its slice at once, in registers; add the sums into the accumulators
// (planar, stride g.stride; unused ones are 1-element dummies, never read: g.accumulate).
// search_limit (planar, stride g.stride): each texel's local search bound when chunk.bounded.
__kernel void march_integrate(HbGrid g, HbMarchChunk chunk, __global const HbDirection* dirs,
                              __global const float* heights, __global const float* search_limit,
                              __global const float* nx, __global const float* ny,
                              __global const float* nz, __global float* acc_c,
                              __global float* acc_ao, __global float* acc_bent,
                              __global float* acc_rnm, __global float* acc_scene,
                              __global const HbSceneBand* scene_bands) {
  const int col0 = get_global_id(0) * LANES;
  const int row = chunk.row_begin + (int)get_global_id(1);
  if (row >= g.height || col0 >= g.stride) return;  // launches round up to whole groups
  const int i = row * g.stride + col0;
  const floatL h0 = VLOADL(heights + row * g.padded_stride + g.guard + col0);
  const floatL n_x = VLOADL(nx + i), n_y = VLOADL(ny + i), n_z = VLOADL(nz + i);
  const floatL limit = chunk.bounded ? VLOADL(search_limit + i) : (floatL)(INFINITY);

  SliceSums sum;
  slice_sums_clear(&sum);
  for (int k = chunk.dir_begin; k < chunk.dir_end; ++k) {
    const HbDirection d = dirs[k];
    floatL where;
    const floatL slope = march_horizon(g, heights, col0, row, h0, d, chunk.steps,
                                       chunk.start_at_zero, limit, &where);
    integrate_slice(&sum, g.accumulate, n_x, n_y, n_z, slope, d.cos_phi, d.sin_phi,
                    scene_bands + k * HB_SCENE_BANDS);
    if (direction_group_ends(k, chunk.dir_end)) {
      accumulate_sums(&sum, g.accumulate, i, g.stride * g.height, acc_c, acc_ao, acc_bent, acc_rnm,
                      acc_scene);
      slice_sums_clear(&sum);
    }
  }
}
