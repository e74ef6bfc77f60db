// The cost model: the shape of its estimates (what grows with what) and the ETA blend. Its
// accuracy against measured bakes is checked in docs/accuracy.md (bench/accuracy.sh).
#include <gtest/gtest.h>

#include "bake/cost_model.hpp"
#include "bake/spec.hpp"

namespace hbake {
namespace {

BakeSpec spec_with(const char* algorithm, int directions, int steps) {
  return parse_spec(
      {{"quality", "custom"},
       {"horizon", {{"algorithm", algorithm}, {"directions", directions}, {"steps", steps}}}});
}

TEST(CostModel, TimeGrowsWithTheWorkAndTheSweepIgnoresSteps) {
  const auto a = estimate_cost(spec_with("march", 32, 64), 1024, 1024);
  const auto b = estimate_cost(spec_with("march", 32, 128), 1024, 1024);
  const auto c = estimate_cost(spec_with("march", 64, 64), 1024, 1024);
  EXPECT_GT(b.seconds, a.seconds);
  EXPECT_GT(c.seconds, a.seconds);
  EXPECT_NEAR(c.horizon_seconds, 2 * a.horizon_seconds, 1e-9);
  EXPECT_GT(estimate_cost(spec_with("march", 32, 64), 2048, 2048).seconds, 3.5 * a.seconds);
  const auto s1 = estimate_cost(spec_with("sweep", 32, 8), 1024, 1024);
  const auto s2 = estimate_cost(spec_with("sweep", 32, 256), 1024, 1024);
  EXPECT_DOUBLE_EQ(s1.seconds, s2.seconds);
  EXPECT_DOUBLE_EQ(estimate_cost(spec_with("sweep", 32, 8), 1024, 1024, 16, 2.0).seconds,
                   2.0 * s1.seconds);
}

// DESIGN principle 3, priced: memory grows with the outputs, never with the directions (the
// sweep holds a fixed batch of slot planes); only the 16-byte table entry per direction does.
TEST(CostModel, MemoryDoesNotGrowWithDirections) {
  for (const char* alg : {"march", "sweep"}) {
    const auto a = estimate_cost(spec_with(alg, 16, 64), 1024, 1024);
    const auto b = estimate_cost(spec_with(alg, 256, 64), 1024, 1024);
    EXPECT_EQ(b.device_bytes - a.device_bytes, 16u * (256 - 16)) << alg;
    EXPECT_GT(a.device_bytes, 1024u * 1024 * 4 * 7) << alg;  // heights, normals, accumulators
  }
  BakeSpec normal_only = spec_with("sweep", 32, 64);
  normal_only.outputs = {MapKind::normal};
  EXPECT_LT(estimate_cost(normal_only, 1024, 1024).device_bytes,
            estimate_cost(spec_with("sweep", 32, 64), 1024, 1024).device_bytes / 2);
}

TEST(CostModel, EtaMovesFromTheModelToTheMeasuredRate) {
  CostEstimate e;
  e.seconds = 10.0;
  EXPECT_DOUBLE_EQ(calibrated_eta(e, 0.0, 0.0), 10.0);
  // Half done in 2 s: the device is 2.5x faster than the model; past a quarter, trust it.
  EXPECT_DOUBLE_EQ(calibrated_eta(e, 2.0, 0.5), 2.0);
  const double early = calibrated_eta(e, 0.1, 0.05);  // 5 % in 0.1 s
  EXPECT_LT(early, 9.5);
  EXPECT_GT(early, 1.9);
  EXPECT_DOUBLE_EQ(calibrated_eta(e, 5.0, 1.0), 0.0);
}

}  // namespace
}  // namespace hbake
