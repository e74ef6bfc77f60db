// The native baseline (bench/native_sweep.hpp) is the yardstick of the engine's speed (issue
// 12), so it must compute the same maps: the same math in scalar C++, checked here against the
// engine's production sweep on maps with long horizons, sharp relief and gentle relief.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <utility>

#include "bake/engine.hpp"
#include "bake/spec.hpp"
#include "native_sweep.hpp"
#include "procedural.hpp"

namespace {

struct Case {
  const char* map;
  int size;
  int directions;
};

class NativeBaseline : public ::testing::TestWithParam<Case> {};

TEST_P(NativeBaseline, AgreesWithTheEngineSweep) {
  const Case c = GetParam();
  const hbake::HeightField field = hbake::bench::sample_map(
      c.size, [&](double u, double v) { return hbake::bench::accuracy_map_value(c.map, u, v); });
  const hbake::BakeSpec spec =
      hbake::parse_spec({{"quality", "production"},
                         {"depth", 0.1},
                         {"borders", "wrap"},
                         {"horizon", {{"directions", c.directions}}},
                         {"outputs", {"shadowed_normal", "ao", "bent_normal"}}});
  ASSERT_EQ(spec.horizon.algorithm, hbake::Algorithm::sweep);
  hbake::Engine engine("any");
  const auto baked = engine.bake(field, spec);
  const auto native = hbake::native::bake(field, spec.depth, c.directions);
  const auto agree = hbake::native::compare(native, baked.maps);
  {
    const auto& e = baked.maps[1].pixels;
    int cnt = 0;
    for (size_t i = 0; i < e.size(); ++i)
      if (std::abs(e[i] - native.ao[i]) > 1e-3) {
        if (cnt++ < 12)
          printf("DBG %s texel c=%zu r=%zu engine %g native %g\n", c.map, i % c.size, i / c.size,
                 e[i], native.ao[i]);
      }
    printf("DBG %s count %d\n", c.map, cnt);
  }
  // Rounding in a different order and nothing else (native_sweep.hpp: FMA contraction decides
  // ties between collinear hull points): close everywhere, exact to 2e-3 wherever the relief
  // has no collinear runs (noise, spikes), a few texels apart on terraces and straight flanks.
  const bool collinear_runs = std::string(c.map) == "cliffs" || std::string(c.map) == "grooves";
  for (const auto& [name, d] : {std::pair{"shadowed_normal", agree.shadowed_normal},
                                {"ao", agree.ao},
                                {"bent_normal", agree.bent_normal}}) {
    EXPECT_LT(d.rms, collinear_runs ? 3e-3 : 2e-5) << c.map << " " << name;
    EXPECT_LE(d.over_1e3, collinear_runs ? 0.03 : 0.0) << c.map << " " << name;
    EXPECT_LT(d.max_abs, collinear_runs ? 0.15 : 2e-3) << c.map << " " << name;
  }
  // And the maps are not trivially equal because nothing is shadowed.
  double darkest = 1.0;
  for (float a : native.ao) darkest = std::min(darkest, static_cast<double>(a));
  EXPECT_LT(darkest, 0.9) << c.map;
}

INSTANTIATE_TEST_SUITE_P(Maps, NativeBaseline,
                         ::testing::Values(Case{"noise", 96, 24}, Case{"cliffs", 128, 32},
                                           Case{"spikes", 128, 32}, Case{"grooves", 80, 40}),
                         [](const auto& info) { return std::string(info.param.map); });

}  // namespace
