// The planner turns a spec into the minimal set of stages (DESIGN principle 2): the requested
// outputs decide what runs, through the map table (maps.hpp): each map names the slice
// integrals it needs, whether it needs the normals, and where its values come from. A
// normal-only bake builds and runs no horizon kernel. With a scene (METHOD 9) the lights decide
// too: shadowed_normal is fitted over their domain, a march stops at the lowest light's slope,
// and a map whose steepest slope cannot reach any light skips the horizon search altogether.
// Every decision carries its reason in words (explain_plan).
#pragma once

#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bake/maps.hpp"
#include "bake/spec.hpp"
#include "common/height_field.hpp"

namespace hbake {

// What the map itself tells the planner, measured once on the heights.
struct SurfaceFacts {
  // tan of the steepest slope of the bilinear surface, in texel units (H = h depth width): a
  // horizon never rises above atan of it (METHOD 9). The steepest slope of a bilinear cell is
  // at one of its corners, along its two edges.
  double max_slope = 0.0;
};
SurfaceFacts surface_facts(const HeightField& field, double depth, Borders borders);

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

  bool accumulates(Accumulator a) const;
};

// `facts`: the map's, when the heights are known (they decide the no-shadow skip); without them
// the plan assumes the map may shadow anything.
Plan plan_bake(const BakeSpec& spec, const std::optional<SurfaceFacts>& facts = std::nullopt);

// The plan as the manifest, the job resource, `hbaked plan` and POST /v1/plans show it:
// {"effects": [{"name", "detail"}], "stages": [{"name", "runs", "reason", "seconds", "bytes"}],
//  "seconds", "bytes"} with the cost model's time (reference machine) and device memory.
nlohmann::json explain_plan(const BakeSpec& spec, const Plan& plan, int width, int height,
                            int lanes = 16);
// The plan for baking `field` with `spec`, explained, without baking: what `hbaked plan` and
// POST /v1/plans answer. Error(non_finite) for NaN/Inf heights, as a bake would refuse them, and
// check_albedo's errors for the albedo image (nullptr: none sent).
nlohmann::json plan_for(const HeightField& field, const BakeSpec& spec,
                        const HeightField* albedo = nullptr, int lanes = 16);

}  // namespace hbake
