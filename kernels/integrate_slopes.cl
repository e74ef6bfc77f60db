// Slice integration from horizon slopes computed elsewhere (one plane of tan(theta_h) per
// direction, planar with the grid's stride): the path for horizon algorithms that produce whole
// direction planes (the sweep), and for checking integrate.cl against given horizons.
__kernel void integrate_slopes(HbGrid g, HbMarchChunk chunk, __global const HbDirection* dirs,
                               __global const float* slopes, __global const float* nx,
                               __global const float* ny, __global const float* nz,
                               __global float* acc_c, __global float* acc_ao,
                               __global float* acc_bent, __global float* acc_rnm,
                               __global float* acc_scene, __global const HbSceneBand* scene_bands) {
  const int col0 = get_global_id(0) * LANES;
  const int row = chunk.row_begin + (int)get_global_id(1);
  if (row >= g.height || col0 >= g.stride) return;  // launches round up to whole groups
  const int i = row * g.stride + col0;
  const int plane = g.stride * g.height;
  const floatL n_x = VLOADL(nx + i), n_y = VLOADL(ny + i), n_z = VLOADL(nz + i);
  SliceSums sum;
  slice_sums_clear(&sum);
  for (int k = chunk.dir_begin; k < chunk.dir_end; ++k) {
    const floatL slope = VLOADL(slopes + (k - chunk.dir_begin) * plane + i);
    integrate_slice(&sum, g.accumulate, n_x, n_y, n_z, slope, dirs[k].cos_phi, dirs[k].sin_phi,
                    scene_bands + k * HB_SCENE_BANDS);
    if (direction_group_ends(k, chunk.dir_end)) {
      accumulate_sums(&sum, g.accumulate, i, plane, acc_c, acc_ao, acc_bent, acc_rnm, acc_scene);
      slice_sums_clear(&sum);
    }
  }
}
