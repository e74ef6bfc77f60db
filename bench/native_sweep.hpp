// The yardstick for the engine's sweep (issue 12): the production bake's horizon and
// integration math — line sweep with an upper convex hull per line (METHOD 3), the texel's
// horizon from the two lines beside it with the derivative at the texel (sweep_layout.cl,
// sampling 3), the closed-form slice integrals (METHOD 4, integrate.cl) and the consistent
// quadrature (finalize.cl) — written as plain scalar C++ with OpenMP over lines and rows, the
// way a careful engineer would write it for a CPU without OpenCL. It reads the engine's
// direction table (layout::sweep_directions), so both sweep the same azimuths with the same
// lines; it shares no kernel code. Wrap borders, unlimited range (the production preset's
// search); its maps agree with the engine's to the tolerance tests/native_sweep_test.cpp states.
#pragma once

#include <vector>

#include "common/height_field.hpp"

namespace hbake::native {

struct Maps {
  int width = 0, height = 0;
  std::vector<float> normal;           // 3 per texel, +Y up the image
  std::vector<float> shadowed_normal;  // 3 per texel
  std::vector<float> ao;               // 1 per texel
  std::vector<float> bent_normal;      // 3 per texel: normalize(shadowed_normal), cosine-weighted
  double horizon_integrate_s = 0.0;    // the sweep and integration of every direction
  double sweep_s = 0.0;                // of which the hull walks
  double total_s = 0.0;                // heights, normals, horizon_integrate, finalize
};

// Wrap borders; heights h * depth * width texels (as the engine); `directions` azimuths
// 2 pi (k + 1/2) / D. Threads: OpenMP's (OMP_NUM_THREADS), every core by default.
Maps bake(const HeightField& field, double depth, int directions);

// How far the baseline's maps are from an engine bake of the same map (the engine's
// shadowed_normal, ao and bent_normal, +Y): per map, over every channel of every texel, the
// largest and the RMS difference and the fraction of values more than 1e-3 apart.
//
// The two differ by rounding only, and rounding decides ties: OpenCL C contracts a * b + c into
// one fused multiply-add by default (FP_CONTRACT on), plain C++ on x86-64 does not, so a line
// sample's height differs in its last bit, and where hull points are collinear (terraces,
// straight flanks) that decides which of them stays the horizon point. Seen from the texel
// (sampling 3) the two choices differ by up to a few hundredths. With FP_CONTRACT OFF in the
// kernels the engine agrees with this baseline to 2e-5 RMS and 2e-3 at worst on every test map
// (checked while writing it).
struct Difference {
  double max_abs = 0.0, rms = 0.0, over_1e3 = 0.0;
};
struct Agreement {
  Difference shadowed_normal, ao, bent_normal;
};
Agreement compare(const Maps& native, const std::vector<MapImage>& engine_maps);

}  // namespace hbake::native
