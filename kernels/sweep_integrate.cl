// Slice integration from the sweep's slot planes (one per direction of the batch): each texel
// takes its slope from the lines on either side (sweep_layout.cl) and integrates it exactly
// like the march (integrate.cl); the sums go into the accumulators once per group of
// HB_DIR_GROUP directions, as the march's do, and the host makes every batch of whole groups,
// so the order of float additions (hence every bit) does not depend on the batch size.
__kernel void sweep_integrate(HbGrid g, HbMarchChunk chunk, HbSlotLayout sl,
                              __global const HbSweepDirection* dirs, __global const float* slots,
                              __global const float* heights, __global const float* nx,
                              __global const float* ny, __global const float* nz,
                              __global float* acc_c, __global float* acc_ao,
                              __global float* acc_bent, __global float* acc_rnm,
                              __global float* acc_scene, __global const HbSceneBand* scene_bands) {
  const int col0 = get_global_id(0) * LANES;
  const int row = chunk.row_begin + (int)get_global_id(1);
  if (row >= g.height || col0 >= g.stride) return;  // launches round up to whole groups
  const int i = row * g.stride + col0;
  const floatL n_x = VLOADL(nx + i), n_y = VLOADL(ny + i), n_z = VLOADL(nz + i);
  const SweepTexel t = sweep_texel(g, heights, col0, row);
  SliceSums sum;
  slice_sums_clear(&sum);
  for (int k = chunk.dir_begin; k < chunk.dir_end; ++k) {
    const HbSweepDirection d = dirs[k];
    const floatL slope = sweep_texel_slope(
        g, d, sl, slots + 2 * (long)(k - chunk.dir_begin) * sl.plane, &t, col0, row);
    integrate_slice(&sum, g.accumulate, n_x, n_y, n_z, slope, d.cos_phi, d.sin_phi,
                    scene_bands + k * HB_SCENE_BANDS);
    if (direction_group_ends(k, chunk.dir_end)) {
      accumulate_sums(&sum, g.accumulate, i, g.stride * g.height, acc_c, acc_ao, acc_bent, acc_rnm,
                      acc_scene);
      slice_sums_clear(&sum);
    }
  }
}

// Horizon map from one slot plane: sin(theta_h) into channel `channel` (dense, interleaved);
// raw != 0: tan(theta_h) itself (tests and the accuracy report look at horizons directly).
__kernel void sweep_horizon_map(HbGrid g, HbSlotLayout sl, HbSweepDirection d, int channel,
                                int out_channels, int raw, __global const float* slots,
                                __global const float* heights, __global float* out) {
  const int col0 = get_global_id(0) * LANES;
  const int row = get_global_id(1);
  if (row >= g.height || col0 >= g.stride) return;
  const SweepTexel t = sweep_texel(g, heights, col0, row);
  const floatL slope = sweep_texel_slope(g, d, sl, slots, &t, col0, row);
  floatL s = select((floatL)(-1.0f), slope / sqrt(1.0f + slope * slope), slope > -INFINITY);
  if (raw) s = slope;
  for (int l = 0; l < LANES; ++l) {
#if LANES == 1
    const float v = s;
#else
    const float v = s[l];
#endif
    if (col0 + l < g.width) out[(row * g.width + col0 + l) * out_channels + channel] = v;
  }
}
