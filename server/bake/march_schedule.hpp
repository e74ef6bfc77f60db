// Direction tables and march step schedules (METHOD 3): the first step is at most one texel and
// steps grow geometrically so that `steps` samples reach the search radius exactly.
#pragma once

#include <optional>
#include <vector>

#include "common/height_field.hpp"
#include "shared/hbake_params.h"

namespace hbake {

// Step schedule reaching `range` texels in `steps` samples: uniform steps of range/steps when
// that is <= 1 texel, otherwise first step 1 and growth r > 1 with sum_{i<steps} r^i = range.
struct StepSchedule {
  double first_step = 1.0;
  double growth = 1.0;
};
StepSchedule step_schedule(double range, int steps);

// Distance the march searches in azimuth phi: max_distance when given (clamp: no farther than
// the longest chord of the map in that azimuth); unlimited: clamp -> that chord, wrap -> two
// tile lengths (the march's reach; the exact early exit ends most rays long before).
double march_range(int width, int height, Borders borders, std::optional<double> radius_texels,
                   double cos_phi, double sin_phi);

// Azimuths phi_k = 2 pi (k + phase) / count, k = 0..count-1, with their schedules.
// Integration uses phase 1/2 (METHOD 4); the horizon map uses phase 0 (phi_0 = +x).
std::vector<HbDirection> march_directions(int count, double phase, int width, int height,
                                          Borders borders, std::optional<double> radius_texels,
                                          int steps);

}  // namespace hbake
