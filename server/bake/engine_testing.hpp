// Entry points for tests and the accuracy report only, kept out of the public engine header:
// the integration on given horizons, and the sweep's raw horizon slopes.
#pragma once

#include <vector>

#include "bake/engine.hpp"
#include "shared/hbake_params.h"

namespace hbake::testing {

// The horizon slopes tan(theta_h) by the sweep at every texel for azimuths 2 pi (k + phase) / D
// (plane k, dense width x height; -INFINITY where there is no sample): D planes at once, so for
// small maps only. The spec gives borders and depth.
std::vector<float> sweep_slopes(Engine& engine, const HeightField& field, const BakeSpec& spec,
                                int directions, double phase = 0.5);

// The integration of METHOD 4 on its own: given unit normals (interleaved x,y,z per texel) and
// D planes of horizon slopes tan(theta_h) (plane k: azimuth 2 pi (k + 1/2) / D, dense width x
// height), the maps of spec.outputs that finalize.cl writes.
std::vector<MapImage> integrate_horizons(Engine& engine, int width, int height,
                                         const std::vector<float>& normals,
                                         const std::vector<float>& slopes, int directions,
                                         const BakeSpec& spec);

// The heights as the kernels read them, laid out on the device and read back: the padded rows
// and the sweep's two walk frames in column strips (device_layout.hpp), for the engine's lane
// width. The spec gives borders and depth.
struct DeviceLayouts {
  HbGrid grid{};
  std::vector<float> texel_heights, padded, strips, strips_transposed;
};
DeviceLayouts device_layouts(Engine& engine, const HeightField& field, const BakeSpec& spec);

}  // namespace hbake::testing
