#include <gtest/gtest.h>

#include <algorithm>

#include "bake/planner.hpp"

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

}  // namespace
}  // namespace hbake
