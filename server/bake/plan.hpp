// A bake's plan: which stages run and why, what the integration accumulates, and the effects
// the scene calls for (planner.hpp makes it; the engine, the cost model and the passes read it).
#pragma once

#include <cmath>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "bake/maps.hpp"

namespace hbake {

// What the map itself tells the planner, measured once on the heights.
struct SurfaceFacts {
  // tan of the steepest slope of the bilinear surface, in texel units (H = h depth width): a
  // horizon never rises above atan of it (METHOD 9). The steepest slope of a bilinear cell is
  // at one of its corners, along its two edges.
  double max_slope = 0.0;
};

// One stage the planner considered: whether it runs and why, in words a user understands.
struct StageDecision {
  std::string name;
  bool runs = false;
  std::string reason;
};

inline constexpr int kBounceStepFactor = 2;

struct Plan {
  bool on_device = true;  // false: the exact CPU reference path (algorithm "exact")
  bool normals = false;
  bool horizon_integrate = false;  // the horizon pass with the slice integration
  bool horizon_map = false;        // the horizon pass writing the horizon map
  bool light_shadows = false;      // the horizon pass toward each fixed light (shadow map)
  // What the integration accumulates (only what some output needs), in table order.
  std::vector<Accumulator> accumulators;
  // Maps with their own kernel over the heights (MapSource::surface), in spec order.
  std::vector<MapKind> surface_maps;
  std::vector<std::string> stages;  // in run order, as reported in the manifest

  // METHOD 9. no_shadow: no texel can shadow any light of the scene, so nothing searches for
  // horizons and shadowed_normal is the normal (closed form). search_slope: a march may stop
  // once nothing farther can rise above it (tan of the lowest light; -inf: exact horizons).
  bool no_shadow = false;
  double search_slope = -INFINITY;
  // METHOD 7: bounces of interreflection after finalize (0: none), and the maps they add to.
  int bounces = 0;
  bool bounce_c = false;   // shadowed_normal
  bool bounce_ao = false;  // ao (scene.interreflection.ao)
  // The bounce's march samples per direction: kBounceStepFactor x horizon.steps (its points
  // need a finer schedule than a horizon; docs/method.md "Interreflection").
  int bounce_steps = 0;
  // The effects the scene calls for ({name, detail}) and every stage considered, in run order.
  std::vector<std::pair<std::string, std::string>> effects;
  std::vector<StageDecision> decisions;
  // The heights' facts the plan was made with (refine_with_surface, planner.hpp); nullopt: made
  // before the heights were read, for a map that may shadow anything.
  std::optional<SurfaceFacts> surface;

  bool accumulates(Accumulator a) const;
};

}  // namespace hbake
