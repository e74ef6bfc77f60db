// A plan as a job record stores it (bake/plan_json.hpp): every field comes back as it went, for
// plans of every kind the planner makes; what is not a stored plan is told apart.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "bake/plan_json.hpp"
#include "bake/planner.hpp"
#include "common/error.hpp"

namespace hbake {
namespace {

using nlohmann::json;

void expect_same(const Plan& a, const Plan& b) {
  EXPECT_EQ(a.on_device, b.on_device);
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.horizon_integrate, b.horizon_integrate);
  EXPECT_EQ(a.horizon_map, b.horizon_map);
  EXPECT_EQ(a.light_shadows, b.light_shadows);
  EXPECT_EQ(a.accumulators, b.accumulators);
  EXPECT_EQ(a.surface_maps, b.surface_maps);
  EXPECT_EQ(a.stages, b.stages);
  EXPECT_EQ(a.no_shadow, b.no_shadow);
  EXPECT_EQ(a.search_slope, b.search_slope);
  EXPECT_EQ(a.bounces, b.bounces);
  EXPECT_EQ(a.bounce_c, b.bounce_c);
  EXPECT_EQ(a.bounce_ao, b.bounce_ao);
  EXPECT_EQ(a.bounce_steps, b.bounce_steps);
  EXPECT_EQ(a.effects, b.effects);
  ASSERT_EQ(a.decisions.size(), b.decisions.size());
  for (std::size_t i = 0; i < a.decisions.size(); ++i) {
    EXPECT_EQ(a.decisions[i].name, b.decisions[i].name);
    EXPECT_EQ(a.decisions[i].runs, b.decisions[i].runs);
    EXPECT_EQ(a.decisions[i].reason, b.decisions[i].reason);
  }
  ASSERT_EQ(a.surface.has_value(), b.surface.has_value());
  if (a.surface) {
    EXPECT_EQ(a.surface->max_slope, b.surface->max_slope);
  }
}

// Plans of every shape: every map, the exact path, a bounded march, the no-shadow skip, bounces,
// fixed lights, surface maps.
std::vector<Plan> plans() {
  const json band = {
      {"lights", {{{"type", "directional"}, {"elevation", {25, 70}}, {"azimuth", {90, 270}}}}}};
  std::vector<Plan> out;
  for (const std::string& m : map_names()) {
    json spec = {{"outputs", {m}}};
    if (m == "shadow")
      spec["scene"] = {{"lights", {{{"type", "directional"}, {"elevation", 40}, {"azimuth", 10}}}}};
    out.push_back(plan_bake(parse_spec(spec)));
  }
  out.push_back(plan_bake(parse_spec({{"horizon", {{"algorithm", "exact"}}}})));
  out.push_back(plan_bake(parse_spec({{"scene", band}, {"horizon", {{"algorithm", "march"}}}})));
  out.push_back(plan_bake(parse_spec({{"scene", band}}), SurfaceFacts{0.1}));
  out.push_back(plan_bake(parse_spec({{"scene", band}}), SurfaceFacts{3.0}));
  out.push_back(plan_bake(
      parse_spec({{"outputs", {"shadowed_normal", "ao"}},
                  {"scene",
                   {{"lights", band["lights"]},
                    {"interreflection", {{"bounces", 2}, {"albedo", 0.5}, {"ao", true}}}}}})));
  return out;
}

TEST(PlanJson, EveryPlanComesBackFieldForField) {
  const std::vector<Plan> all = plans();
  // The set covers every kind of field: guard it, so the round trip below tests them all.
  auto any = [&](auto pred) { return std::any_of(all.begin(), all.end(), pred); };
  EXPECT_TRUE(any([](const Plan& p) { return p.bounces > 0 && p.bounce_ao; }));
  EXPECT_TRUE(any([](const Plan& p) { return p.no_shadow && p.surface; }));
  EXPECT_TRUE(any([](const Plan& p) { return !p.on_device; }));
  EXPECT_TRUE(any([](const Plan& p) { return std::isfinite(p.search_slope); }));
  EXPECT_TRUE(any([](const Plan& p) { return p.light_shadows && !p.surface_maps.empty(); }) ||
              (any([](const Plan& p) { return p.light_shadows; }) &&
               any([](const Plan& p) { return !p.surface_maps.empty(); })));
  for (const Plan& p : all) {
    const json stored = plan_to_json(p);
    const std::optional<Plan> back = plan_from_json(json::parse(stored.dump()));
    ASSERT_TRUE(back) << stored.dump();
    expect_same(*back, p);
    EXPECT_EQ(plan_to_json(*back), stored);
  }
}

TEST(PlanJson, TheBoundedSearchSlopeAndTheSurfaceSurvive) {
  const Plan bounded = plan_bake(parse_spec(
      {{"scene",
        {{"lights", {{{"type", "directional"}, {"elevation", {30, 60}}, {"azimuth", {0, 90}}}}}}},
       {"horizon", {{"algorithm", "march"}}}}));
  ASSERT_TRUE(std::isfinite(bounded.search_slope));
  EXPECT_DOUBLE_EQ(plan_from_json(plan_to_json(bounded))->search_slope, std::tan(M_PI / 6));
  const Plan exact_horizons = plan_bake(parse_spec(json::object()));
  EXPECT_EQ(exact_horizons.search_slope, -INFINITY);
  EXPECT_TRUE(plan_to_json(exact_horizons)["search_slope"].is_null());
  EXPECT_EQ(plan_from_json(plan_to_json(exact_horizons))->search_slope, -INFINITY);
}

// What an older daemon stored (the explained plan, or null) is not a plan: the caller plans
// again. A stored plan that is damaged is an error, never a plan with fields missing.
TEST(PlanJson, TellsAStoredPlanFromAnythingElse) {
  EXPECT_FALSE(plan_from_json(nullptr));
  EXPECT_FALSE(plan_from_json(
      explain_plan(parse_spec(json::object()), plan_bake(parse_spec(json::object())), 64, 64)));
  json damaged = plan_to_json(plan_bake(parse_spec(json::object())));
  damaged.erase("stages");
  EXPECT_THROW(plan_from_json(damaged), Error);
  json unknown = plan_to_json(plan_bake(parse_spec(json::object())));
  unknown["accumulators"] = {"c", "glow"};
  try {
    plan_from_json(unknown);
    FAIL() << "an unknown accumulator was read";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::internal);
    EXPECT_NE(std::string(e.what()).find("glow"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace hbake
