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

#include "bake/cost_model.hpp"
#include "bake/maps.hpp"
#include "bake/plan.hpp"
#include "bake/spec.hpp"
#include "common/height_field.hpp"

namespace hbake {

// The map's facts, measured once on the heights.
SurfaceFacts surface_facts(const HeightField& field, double depth, Borders borders);

// `facts`: the map's, when the heights are known (they decide the no-shadow skip); without them
// the plan assumes the map may shadow anything (plan.surface stays empty).
Plan plan_bake(const BakeSpec& spec, const std::optional<SurfaceFacts>& facts = std::nullopt);

// The one place a plan made before the heights were read meets them: the plan as it stands when
// it already knows its surface (plan.surface), else the plan those facts give (only the no-shadow
// skip depends on them, METHOD 9). Engine::bake calls it; a job planned at submission, where the
// heights are decoded, arrives refined and passes through unchanged.
Plan refine_with_surface(const BakeSpec& spec, Plan plan, const SurfaceFacts& facts);

// The plan as the manifest, the job resource, `hbaked plan` and POST /v1/plans show it:
// {"effects": [{"name", "detail"}], "stages": [{"name", "runs", "reason", "seconds", "bytes"}],
//  "seconds", "bytes"} with the cost model's time (reference machine) and device memory.
nlohmann::json explain_plan(const BakeSpec& spec, const Plan& plan, int width, int height,
                            int lanes = 16);
// The plan for baking `field` with `spec`, knowing its surface: what a submission stores with
// the job and `hbaked plan` explains. Error(non_finite) for NaN/Inf heights, as a bake would
// refuse them, and check_albedo's errors for the albedo image (nullptr: none sent).
Plan plan_job(const HeightField& field, const BakeSpec& spec, const HeightField* albedo = nullptr);

// plan_job explained: what `hbaked plan` and POST /v1/plans answer.
nlohmann::json plan_for(const HeightField& field, const BakeSpec& spec,
                        const HeightField* albedo = nullptr, int lanes = 16);

}  // namespace hbake
