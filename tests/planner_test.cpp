#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "bake/cost_model.hpp"
#include "bake/planner.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

bool has(const Plan& p, const std::string& stage) {
  return std::find(p.stages.begin(), p.stages.end(), stage) != p.stages.end();
}

BakeSpec with(std::vector<MapKind> outputs) {
  BakeSpec s;
  s.outputs = std::move(outputs);
  return s;
}

TEST(Planner, NormalOnlyNeedsNoHorizons) {
  const Plan p = plan_bake(with({MapKind::normal}));
  EXPECT_TRUE(p.normals);
  EXPECT_FALSE(p.horizon_integrate);
  EXPECT_FALSE(p.horizon_map);
  EXPECT_FALSE(has(p, "horizon_integrate"));
}

TEST(Planner, EachMapAccumulatesOnlyWhatItNeeds) {
  const Plan ao = plan_bake(with({MapKind::ao}));
  EXPECT_TRUE(ao.accumulates(Accumulator::ao));
  EXPECT_FALSE(ao.accumulates(Accumulator::c));
  EXPECT_FALSE(ao.accumulates(Accumulator::bent_uniform));

  BakeSpec bent = with({MapKind::bent_normal});
  EXPECT_TRUE(plan_bake(bent).accumulates(Accumulator::c));  // cosine weighting = normalize(c)
  bent.bent_weighting = BentWeighting::uniform;
  const Plan u = plan_bake(bent);
  EXPECT_TRUE(u.accumulates(Accumulator::bent_uniform));
  EXPECT_FALSE(u.accumulates(Accumulator::c));
}

TEST(Planner, HorizonMapAloneSkipsIntegration) {
  const Plan p = plan_bake(with({MapKind::horizon}));
  EXPECT_TRUE(p.horizon_map);
  EXPECT_FALSE(p.horizon_integrate);
  EXPECT_FALSE(p.normals);
  EXPECT_FALSE(has(p, "finalize"));
}

TEST(Planner, ExactAlgorithmRunsOnTheCpuReference) {
  BakeSpec s = with({MapKind::ao});
  s.horizon.algorithm = Algorithm::exact;
  const Plan p = plan_bake(s);
  EXPECT_FALSE(p.on_device);
  EXPECT_EQ(p.stages, std::vector<std::string>{"reference"});
}

TEST(Planner, RnmShadowedIntegratesClassicNeedsOnlyNormals) {
  BakeSpec s = with({MapKind::rnm});
  const Plan shadowed = plan_bake(s);
  EXPECT_TRUE(shadowed.accumulates(Accumulator::rnm));
  EXPECT_TRUE(shadowed.horizon_integrate);
  EXPECT_FALSE(shadowed.accumulates(Accumulator::c));
  EXPECT_FALSE(shadowed.accumulates(Accumulator::ao));
  s.rnm_shadowed = false;
  const Plan classic = plan_bake(s);
  EXPECT_FALSE(classic.accumulates(Accumulator::rnm));
  EXPECT_FALSE(classic.horizon_integrate);
  EXPECT_TRUE(classic.normals);
  EXPECT_TRUE(has(classic, "finalize"));
}

BakeSpec scene_spec(const nlohmann::json& scene, const nlohmann::json& extra = {}) {
  nlohmann::json j = {{"scene", scene}};
  if (extra.is_object())
    for (const auto& [k, v] : extra.items()) j[k] = v;
  return parse_spec(j);
}

const nlohmann::json kBand = {
    {"lights", {{{"type", "directional"}, {"elevation", {25, 70}}, {"azimuth", {90, 270}}}}}};

const StageDecision& decision(const Plan& p, const std::string& name) {
  for (const auto& d : p.decisions)
    if (d.name == name) return d;
  throw std::runtime_error("no decision for " + name);
}

// A map whose steepest slope stays below the lowest light needs no horizon search, and the plan
// says why with the numbers; one slope above it keeps the search.
TEST(Planner, NoShadowPossibleSkipsTheHorizonStageAndSaysWhy) {
  const BakeSpec s = scene_spec(kBand);
  const Plan skip = plan_bake(s, SurfaceFacts{0.31});
  EXPECT_TRUE(skip.no_shadow);
  EXPECT_FALSE(skip.horizon_integrate);
  EXPECT_FALSE(has(skip, "horizon_integrate"));
  EXPECT_TRUE(has(skip, "finalize"));
  const StageDecision& d = decision(skip, "horizon_integrate");
  EXPECT_FALSE(d.runs);
  EXPECT_NE(d.reason.find("steepest slope 0.31 < tan 25° = 0.466"), std::string::npos) << d.reason;

  const Plan search = plan_bake(s, SurfaceFacts{0.47});
  EXPECT_FALSE(search.no_shadow);
  EXPECT_TRUE(search.horizon_integrate);
  EXPECT_TRUE(search.accumulates(Accumulator::scene_c));
  // Without the map's facts the planner cannot know: it searches.
  EXPECT_TRUE(plan_bake(s).horizon_integrate);
}

// The heights enter a plan in one step: a plan made without them is refined to what the planner
// makes with them; a plan that knows its surface (a job's, made at submission) is carried as is.
TEST(Planner, RefineWithSurfaceIsTheOneStepTheHeightsAdd) {
  const BakeSpec s = scene_spec(kBand);
  const Plan before = plan_bake(s);
  EXPECT_FALSE(before.surface);
  const Plan refined = refine_with_surface(s, before, SurfaceFacts{0.31});
  EXPECT_TRUE(refined.no_shadow);
  ASSERT_TRUE(refined.surface);
  EXPECT_EQ(refined.surface->max_slope, 0.31);
  EXPECT_EQ(refined.decisions.size(), plan_bake(s, SurfaceFacts{0.31}).decisions.size());
  const Plan carried = refine_with_surface(s, refined, SurfaceFacts{5.0});
  EXPECT_TRUE(carried.no_shadow);
  EXPECT_EQ(carried.surface->max_slope, 0.31);
}

// A sky, interreflection or a map that needs the hemisphere (ao) keeps the full search.
TEST(Planner, SkyOrHemisphereMapsKeepTheFullSearch) {
  nlohmann::json with_sky = kBand;
  with_sky["lights"].push_back({{"type", "sky"}, {"weight", 0.3}});
  const Plan sky = plan_bake(scene_spec(with_sky), SurfaceFacts{0.01});
  EXPECT_FALSE(sky.no_shadow);
  EXPECT_TRUE(sky.accumulates(Accumulator::ao));  // the sky picks ao
  EXPECT_EQ(sky.search_slope, -INFINITY);
  const Plan ao =
      plan_bake(scene_spec(kBand, {{"outputs", {"shadowed_normal", "ao"}}}), SurfaceFacts{0.01});
  EXPECT_FALSE(ao.no_shadow);
  EXPECT_NE(decision(ao, "horizon_integrate").reason.find("ao needs the whole hemisphere"),
            std::string::npos)
      << decision(ao, "horizon_integrate").reason;
}

// Interreflection (METHOD 7) keeps the full search even on a map that could not shadow the band
// (the bounce needs every occluder), runs after finalize with its cost, and says where it goes.
TEST(Planner, InterreflectionRunsABounceStageAfterFinalize) {
  nlohmann::json bounce = kBand;
  bounce["interreflection"] = {{"bounces", 2}, {"albedo", 0.4}};
  const Plan p = plan_bake(scene_spec(bounce), SurfaceFacts{0.01});
  EXPECT_FALSE(p.no_shadow);
  EXPECT_EQ(p.search_slope, -INFINITY);
  EXPECT_EQ(p.bounces, 2);
  EXPECT_TRUE(p.bounce_c);
  EXPECT_FALSE(p.bounce_ao);
  const auto finalize = std::find(p.stages.begin(), p.stages.end(), "finalize");
  ASSERT_NE(finalize, p.stages.end());
  EXPECT_EQ(*(finalize + 1), "bounce");
  EXPECT_NE(decision(p, "bounce").reason.find("2 bounces into shadowed_normal"), std::string::npos)
      << decision(p, "bounce").reason;
  EXPECT_NE(
      std::find(p.effects.begin(), p.effects.end(),
                std::pair<std::string, std::string>{"interreflection", "2 bounces, albedo 0.4"}),
      p.effects.end());
  const auto costs = stage_costs(scene_spec(bounce), p, 512, 512);
  for (const StageCost& c : costs)
    if (c.name == "bounce") {
      EXPECT_GT(c.seconds, 0.0);
      EXPECT_GE(c.bytes, 5ull * 512 * 512 * 4);
    }
  // bounces 0: the stage is listed, does not run, and says why.
  bounce["interreflection"]["bounces"] = 0;
  const Plan none = plan_bake(scene_spec(bounce), SurfaceFacts{5.0});
  EXPECT_EQ(none.bounces, 0);
  EXPECT_FALSE(has(none, "bounce"));
  EXPECT_EQ(decision(none, "bounce").reason, "scene.interreflection.bounces is 0");
}

// The march stops at the lowest light's slope; the reason names the bound.
TEST(Planner, MarchSearchIsBoundedByTheLowestLight) {
  const Plan p =
      plan_bake(scene_spec(kBand, {{"horizon", {{"algorithm", "march"}}}}), SurfaceFacts{5.0});
  EXPECT_NEAR(p.search_slope, std::tan(25.0 * std::numbers::pi / 180.0), 1e-12);
  EXPECT_NE(decision(p, "horizon_integrate").reason.find("bounded search"), std::string::npos);
  EXPECT_EQ(plan_bake(with({MapKind::shadowed_normal})).search_slope, -INFINITY);
}

// The steepest slope of the bilinear surface, in texel units: a one-texel spike and a cliff
// across the wrap seam are found; across the seam only with wrap.
TEST(Planner, SurfaceFactsFindSpikesAndCliffsAcrossTheSeam) {
  const HeightField flat = test::flat(16, 16);
  EXPECT_EQ(surface_facts(flat, 0.05, Borders::wrap).max_slope, 0.0);
  HeightField spike = test::flat(16, 16, 0.0f);
  spike.values[5 * 16 + 7] = 1.0f;
  // A corner of a cell touching the spike: both edges rise by depth * width = 0.8.
  EXPECT_NEAR(surface_facts(spike, 0.05, Borders::clamp).max_slope, std::hypot(0.8, 0.8), 1e-9);
  // A ramp 0..15/16 along x: 1/16 per texel inside, a drop of 15/16 across the seam.
  const HeightField ramp = test::plane(16, 8, 0.0f, 1.0f / 16.0f, 0.0f);
  const double inside = surface_facts(ramp, 0.05, Borders::clamp).max_slope;
  const double seam = surface_facts(ramp, 0.05, Borders::wrap).max_slope;
  EXPECT_NEAR(inside, 0.05, 1e-6);
  EXPECT_GT(seam, 10 * inside);
  // The cliff at the seam (0.75) keeps the search for a sun at 30 degrees (tan 0.577) under
  // wrap; without the seam (clamp) the ramp cannot shadow it.
  const BakeSpec s = scene_spec({{"lights", {{{"type", "directional"}, {"elevation", 30}}}}});
  EXPECT_FALSE(plan_bake(s, surface_facts(ramp, 0.05, Borders::wrap)).no_shadow);
  EXPECT_TRUE(plan_bake(s, surface_facts(ramp, 0.05, Borders::clamp)).no_shadow);
}

// explain_plan: every stage considered, with the cost model's seconds and bytes, summing to
// the totals.
TEST(Planner, ExplanationListsEveryStageWithItsCost) {
  const BakeSpec s = scene_spec(kBand, {{"outputs", {"shadowed_normal", "normal"}}});
  const Plan p = plan_bake(s, SurfaceFacts{2.0});
  const nlohmann::json j = explain_plan(s, p, 256, 128);
  ASSERT_EQ(j["effects"].size(), 1u);
  EXPECT_EQ(j["effects"][0]["name"], "light_range");
  EXPECT_NE(j["effects"][0]["detail"].get<std::string>().find("elevation 25°–70°"),
            std::string::npos)
      << j["effects"][0];
  double seconds = 0;
  for (const auto& st : j["stages"]) {
    for (const char* key : {"name", "runs", "reason", "seconds", "bytes"})
      EXPECT_TRUE(st.contains(key)) << st;
    EXPECT_FALSE(st["reason"].get<std::string>().empty()) << st;
    seconds += st["seconds"].get<double>();
  }
  EXPECT_NEAR(seconds, j["seconds"].get<double>(), 1e-9);
  EXPECT_GT(j["bytes"].get<std::uint64_t>(), 0u);
}

}  // namespace
}  // namespace hbake
