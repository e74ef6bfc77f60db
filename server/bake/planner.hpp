// The planner turns a spec into the minimal set of stages (DESIGN principle 2): the requested
// outputs decide what runs. A normal-only bake builds and runs no horizon kernel.
#pragma once

#include <string>
#include <vector>

#include "bake/spec.hpp"

namespace hbake {

struct Plan {
  bool on_device = true;  // false: the exact CPU reference path (algorithm "exact")
  bool normals = false;
  bool horizon_integrate = false;  // fused march + slice integration
  bool horizon_map = false;
  // What the integration accumulates (only what some output needs).
  bool accumulate_c = false;
  bool accumulate_ao = false;
  bool accumulate_bent_uniform = false;
  bool accumulate_rnm = false;      // self-shadowed rnm: the occluded part of each basis lobe
  std::vector<std::string> stages;  // in run order, as reported in the manifest
};

Plan plan_bake(const BakeSpec& spec);

}  // namespace hbake
