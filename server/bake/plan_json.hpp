// A plan as a job record stores it (the job store's `plan` column, job.json): every field of
// Plan (plan.hpp), so that the worker, downloads and renders run the plan made at submission
// instead of planning again. explain_plan (planner.hpp) is what users read; this is what the
// daemon reads back.
#pragma once

#include <optional>

#include <nlohmann/json.hpp>

#include "bake/plan.hpp"

namespace hbake {

// {"format": "hbake.plan/1", ...}: search_slope -inf as null, accumulators and maps by name.
nlohmann::json plan_to_json(const Plan& plan);

// The plan plan_to_json wrote. nullopt for JSON that is not one (null, or the explained plan a
// daemon from before typed plans stored): the caller plans again from the spec then.
// Error(internal) for a stored plan that claims the format but is malformed.
std::optional<Plan> plan_from_json(const nlohmann::json& j);

}  // namespace hbake
