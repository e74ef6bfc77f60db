// Lane packing. LANES adjacent texels of one row share a work-item: at every march step their
// samples are at the same fractional offset, so the bilinear weights are shared and the loads
// are contiguous vectors. LANES is a build option per device (wide on CPUs, 1 on GPUs).
#ifndef LANES
#define LANES 1
#endif

#if LANES == 1
typedef float floatL;
typedef int intL;
#define VLOADL(p) (*(p))
#define VSTOREL(v, p) (*(p) = (v))
#define ANYL(m) (m)
#define ALLL(m) (m)
#define LANE_IOTA 0.0f
#else
#define HB_CAT_(a, b) a##b
#define HB_CAT(a, b) HB_CAT_(a, b)
typedef HB_CAT(float, LANES) floatL;
typedef HB_CAT(int, LANES) intL;
#define VLOADL(p) HB_CAT(vload, LANES)(0, (p))
#define VSTOREL(v, p) HB_CAT(vstore, LANES)((v), 0, (p))
#define ANYL(m) any(m)
#define ALLL(m) all(m)
#if LANES == 2
#define LANE_IOTA ((float2)(0.0f, 1.0f))
#elif LANES == 4
#define LANE_IOTA ((float4)(0.0f, 1.0f, 2.0f, 3.0f))
#elif LANES == 8
#define LANE_IOTA ((float8)(0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f, 7.0f))
#elif LANES == 16
#define LANE_IOTA                                                                             \
  ((float16)(0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f, 7.0f, 8.0f, 9.0f, 10.0f, 11.0f, 12.0f, \
             13.0f, 14.0f, 15.0f))
#else
#error "LANES must be 1, 2, 4, 8 or 16"
#endif
#endif

// Valve's radiosity-normal-map basis (METHOD 5): RNM_B0X, RNM_B12X, RNM_B1Y, RNM_BZ come from the
// host's one definition (server/bake/rnm_basis.hpp) as build options.
#if !defined(RNM_B0X) || !defined(RNM_B12X) || !defined(RNM_B1Y) || !defined(RNM_BZ)
#error "the RNM basis is a build option (rnm_basis_options)"
#endif

inline int wrap_index(int i, int n) {
  int r = i % n;
  return r < 0 ? r + n : r;
}

// Height at an integer texel of the guarded buffer, with the border rule applied.
inline float texel_height(HbGrid g, __global const float* heights, int col, int row) {
  if (g.wrap) {
    col = wrap_index(col, g.width);
    row = wrap_index(row, g.height);
  } else {
    col = clamp(col, 0, g.width - 1);
    row = clamp(row, 0, g.height - 1);
  }
  return heights[row * g.padded_stride + g.guard + col];
}

// texel_height for a texel at most one step outside the map: the column reads the guard (which
// holds the border rule's values, guard >= 2), the row wraps or clamps with a compare. No integer
// division: `%` does not vectorise across work-items (the normals took 0.13 s at 2048^2 with it).
inline float texel_height_near(HbGrid g, __global const float* heights, int col, int row) {
  if (g.wrap)
    row = row < 0 ? row + g.height : (row >= g.height ? row - g.height : row);
  else
    row = clamp(row, 0, g.height - 1);
  return heights[row * g.padded_stride + g.guard + col];
}
