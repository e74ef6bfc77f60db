#include <gtest/gtest.h>

#include <cmath>

#include "bake/march_schedule.hpp"

namespace hbake {
namespace {

double reach(const StepSchedule& s, int steps) {
  double t = 0, step = s.first_step;
  for (int i = 0; i < steps; ++i) t += step, step *= s.growth;
  return t;
}

TEST(MarchSchedule, StepsReachTheRangeExactly) {
  for (double range : {0.5, 10.0, 64.0, 300.0, 5000.0})
    for (int steps : {8, 32, 64, 256}) {
      const StepSchedule s = step_schedule(range, steps);
      EXPECT_LE(s.first_step, 1.0);  // METHOD 3: at most one texel near the start
      EXPECT_GE(s.growth, 1.0);
      EXPECT_NEAR(reach(s, steps), range, 1e-6 * range) << range << " " << steps;
    }
}

TEST(MarchSchedule, ShortRangesUseUniformSubTexelSteps) {
  const StepSchedule s = step_schedule(16.0, 64);
  EXPECT_DOUBLE_EQ(s.first_step, 0.25);
  EXPECT_DOUBLE_EQ(s.growth, 1.0);
}

TEST(MarchSchedule, ClampRangeIsTheChordInThatAzimuth) {
  EXPECT_DOUBLE_EQ(march_range(33, 17, Borders::clamp, std::nullopt, 1.0, 0.0), 32.0);
  EXPECT_DOUBLE_EQ(march_range(33, 17, Borders::clamp, std::nullopt, 0.0, 1.0), 16.0);
  EXPECT_DOUBLE_EQ(march_range(33, 17, Borders::clamp, 5.0, 1.0, 0.0), 5.0);
  EXPECT_DOUBLE_EQ(march_range(33, 17, Borders::wrap, std::nullopt, 1.0, 0.0), 66.0);
}

TEST(MarchSchedule, DirectionsAreMidpointAzimuths) {
  const auto d = march_directions(4, 0.5, 16, 16, Borders::wrap, std::nullopt, 32);
  ASSERT_EQ(d.size(), 4u);
  EXPECT_NEAR(d[0].cos_phi, std::cos(M_PI / 4), 1e-7);
  EXPECT_NEAR(d[0].sin_phi, std::sin(M_PI / 4), 1e-7);
  EXPECT_NEAR(d[3].sin_phi, std::sin(7 * M_PI / 4), 1e-7);
  const auto h = march_directions(4, 0.0, 16, 16, Borders::wrap, std::nullopt, 32);
  EXPECT_FLOAT_EQ(h[0].cos_phi, 1.0f);
  EXPECT_NEAR(h[1].sin_phi, 1.0f, 1e-7);
}

}  // namespace
}  // namespace hbake
