/* Parameter structs shared by host (C++) and device (OpenCL C). Fixed-width 4-byte fields only,
 * no pointers, no vectors: the layout is identical on both sides (host static_asserts sizes). */
#ifndef HBAKE_PARAMS_H
#define HBAKE_PARAMS_H

/* Device side: __OPENCL_C_VERSION__ is the language version every OpenCL C 1.2+ compiler defines;
 * __OPENCL_VERSION__ (the device's version) is left to the runtime, and clang alone does not
 * define it (scripts/strict-kernels.sh compiles with clang directly). */
#if defined(__OPENCL_C_VERSION__) || defined(__OPENCL_VERSION__)
typedef int hb_int;
typedef float hb_float;
#else
#include <stdint.h>
typedef int32_t hb_int;
typedef float hb_float;
#endif

/* Geometry of one bake's buffers. Planar per-texel buffers (one float per texel and channel)
 * have row stride `stride` = width rounded up to the lane width. The height buffer (heights in
 * texel units) has `guard` extra columns on each side, row stride `padded_stride`; with wrap
 * borders the guards hold the wrapped columns, with clamp the edge value (never used unmasked). */
typedef struct {
  hb_int width;
  hb_int height;
  hb_int stride;
  hb_int guard;
  hb_int padded_stride;
  hb_int wrap;    /* 1: wrap borders, 0: clamp */
  hb_float h_max; /* highest height in the map, texel units (exact early-exit bound) */
  /* March: a lane may stop once nothing farther can rise above max(best, search_slope) (METHOD
   * 9 bounded search: tan of the scene's lowest light; -INFINITY: no bound, exact horizons). */
  hb_float search_slope;
  /* What this bake computes, as kernel arguments rather than build options, so one program
   * serves every output set (issue 12: no compile for a new set): HB_ACC_* bits, the integrals
   * the integration kernels sum; HB_OUT_* bits, the maps finalize.cl writes. */
  hb_int accumulate;
  hb_int outputs;
} HbGrid;

/* HbGrid.accumulate: one bit per accumulator, in the host's accumulator-table order (maps.cpp). */
#define HB_ACC_C 1
#define HB_ACC_AO 2
#define HB_ACC_BENT_UNIFORM 4
#define HB_ACC_RNM 8
#define HB_ACC_C_SCENE 16
/* HbGrid.outputs: the finalize maps (maps.cpp's map table). */
#define HB_OUT_NORMAL 1
#define HB_OUT_SHADOWED_NORMAL 2
#define HB_OUT_AO 4
#define HB_OUT_BENT_COSINE 8
#define HB_OUT_BENT_UNIFORM 16
#define HB_OUT_RNM 32

/* One chunk of a horizon launch: a band of rows and a range of directions. */
typedef struct {
  hb_int row_begin;
  hb_int rows; /* rows in the band; the last band is padded, extra rows do nothing */
  hb_int dir_begin;
  hb_int dir_end;
  hb_int steps;         /* march samples per direction */
  hb_int start_at_zero; /* wrap + unlimited range: horizon slope starts at 0 (METHOD 3) */
  hb_int out_channels;  /* horizon map: channels per texel in the output */
  hb_int bounded;       /* 1: the search ends at each texel's local bound (search_bound.hpp) */
} HbMarchChunk;

/* One azimuth: tangent direction (cos, sin) and the march step schedule
 * t_1 = first_step, step_{i+1} = growth * step_i (growth 1: uniform steps). */
typedef struct {
  hb_float cos_phi;
  hb_float sin_phi;
  hb_float first_step;
  hb_float growth;
} HbDirection;

/* Scale factors for turning accumulated slice integrals into maps (computed in double on the
 * host from the number of directions, METHOD 4). */
typedef struct {
  hb_float c_scale;    /* 3 dphi / (2 pi) */
  hb_float ao_scale;   /* dphi / pi */
  hb_float bent_scale; /* dphi, against pi N */
  hb_float y_sign;     /* +1 for normal_y "+Y", -1 for "-Y" (applied at output only) */
} HbFinalize;

/* Radiosity normal map (METHOD 5, finalize.cl): per basis vector b_i, 1 / the sum over the D
 * azimuths of the lobe's whole cosine-weighted slice integral above z = 0 (a per-azimuth
 * constant, summed in double on the host), and whether the weights are self-shadowed. */
typedef struct {
  hb_float inv_whole0;
  hb_float inv_whole1;
  hb_float inv_whole2;
  hb_int shadowed; /* 0: classic RNM weights max(0, N.b_i) */
} HbRnmFinalize;

/* Planes per texel in the accumulators (planar, stride * height floats each): the occluded
 * integrals, then the same integrals over the whole front half of every slice (integrate.cl,
 * docs/numerics.md "consistent quadrature"). */
#define HB_ACC_C_PLANES 6
#define HB_ACC_AO_PLANES 2
#define HB_ACC_BENT_PLANES 6
#define HB_ACC_RNM_PLANES 3   /* occluded part of each RNM basis lobe */
#define HB_ACC_SCENE_PLANES 3 /* scene-aware projection: band-weighted occluded (omega.N) omega */
/* Directions whose slice sums are added to the accumulators together; launches cover whole
 * groups, so chunking never changes the order of float additions. */
#define HB_DIR_GROUP 4

/* Scene-aware projection (METHOD 9, bake/scene.hpp): per integration direction, HB_SCENE_BANDS
 * elevation bands of the light domain, ascending, with their weights; the first band of weight 0
 * ends the list. */
#define HB_SCENE_BANDS 8
typedef struct {
  hb_float s0, c0; /* sin, cos of the band's lowest elevation */
  hb_float s1, c1; /* and of its highest */
  hb_float weight; /* (w - base) x the fraction of the slice it covers; 0: no more bands */
  hb_float reserved[3];
} HbSceneBand;

/* finalize.cl with a scene: c = N - A (N - c_seed) - C O, A and C row-major 3x3 (scene.hpp). */
typedef struct {
  hb_float a[9];
  hb_float c[9];
  hb_float reserved[2];
} HbSceneFinalize;

/* Interreflection (bounce.cl, METHOD 7): one bounce adds the gathered sums to the bounce-0
 * maps; albedo_map 0: every texel reflects `albedo`, 1: the albedo plane. */
typedef struct {
  hb_int cap_c;    /* 1: hold c . N >= 0 (the seed's projection; a scene fit is left as is) */
  hb_float y_sign; /* the maps' y as stored (normal_y), as HbFinalize */
  hb_float albedo;
  hb_int albedo_map;
  hb_int want_c; /* gather and apply shadowed_normal */
  hb_int want_ao;
  hb_int reserved[2];
} HbBounce;

/* Sweep (horizon_sweep.cl): lines run along the rows of a "walk frame" B, which is the height
 * map itself for steep azimuths (|sin| > |cos|) and its transpose otherwise, so that the LANES
 * adjacent lines of a work-item always read adjacent memory. Line j passes B-column
 * j + line_slope * r at B-row r. */
typedef struct {
  hb_float cos_phi; /* azimuth, tangent frame */
  hb_float sin_phi;
  hb_float line_slope; /* B-columns per B-row along the lines, |line_slope| <= 1 */
  hb_int transposed;   /* 1: B is the transposed map (rows of B = columns of the map) */
} HbSweepDirection;

/* Hull entries kept per line in the sweep's stack scratch (a power of two; a ring beyond: a hull
 * deeper than that forgets its farthest points). Fixed, so no map size compiles a program. */
#define HB_SWEEP_STACK_CAP 2048

/* One sweep launch: a range of lines of one direction. */
typedef struct {
  hb_int line_begin;    /* first line (B-column at B-row 0) */
  hb_int line_end;      /* one past the last */
  hb_int walk_sign;     /* +1: occluders lie toward larger B-rows (the walk goes down) */
  hb_int preroll_cap;   /* wrap: most samples a line is pre-rolled */
  hb_float step_length; /* texels between walk samples: sqrt(1 + line_slope^2) */
  hb_int stack_lines;   /* lines per launch: the stride of the hull stack scratch */
  hb_int slot_pair;     /* this direction's pair of slot planes in the batch (2 per direction) */
  hb_int preroll_min;   /* wrap: fewest samples a line is pre-rolled */
} HbSweepChunk;

/* Slot planes: per direction, the horizon slope of every line sample, stored at the texel
 * (floor of its position across the lines, its walk row), with one guard row and column in front
 * (row -1, column -1) so both neighbouring lines of a texel are contiguous vector loads. */
typedef struct {
  hb_int stride; /* row stride of a slot plane */
  hb_int plane;  /* elements per slot plane: stride * (height + 1) */
  hb_int reserved0;
  hb_int reserved1;
} HbSlotLayout;

/* A surface map's kernel parameters (maps.hpp SurfaceKernel: the host fills them from the spec
 * and the map size; what each slot means is the map's own, documented in its kernel file). */
typedef struct {
  hb_float p[12];
  hb_int i[4];
} HbSurfaceParams;

#endif
