// The planner turns a spec into the minimal set of stages (DESIGN principle 2): the requested
// outputs decide what runs, through the map table (maps.hpp): each map names the slice
// integrals it needs, whether it needs the normals, and where its values come from. A
// normal-only bake builds and runs no horizon kernel.
#pragma once

#include <string>
#include <vector>

#include "bake/maps.hpp"
#include "bake/spec.hpp"

namespace hbake {

struct Plan {
  bool on_device = true;  // false: the exact CPU reference path (algorithm "exact")
  bool normals = false;
  bool horizon_integrate = false;  // the horizon pass with the slice integration
  bool horizon_map = false;        // the horizon pass writing the horizon map
  // What the integration accumulates (only what some output needs), in table order.
  std::vector<Accumulator> accumulators;
  // Maps with their own kernel over the heights (MapSource::surface), in spec order.
  std::vector<MapKind> surface_maps;
  std::vector<std::string> stages;  // in run order, as reported in the manifest

  bool accumulates(Accumulator a) const;
};

Plan plan_bake(const BakeSpec& spec);

}  // namespace hbake
