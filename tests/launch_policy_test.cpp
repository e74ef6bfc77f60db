// The launch policy's GPU branch (work_groups.hpp: lanes 1, the runtime's work-groups for texel
// launches, sweep groups of the kernel's preferred multiple with the global size rounded up past
// the last line, GPU chunking and sweep scratch) is what production runs on GPUs, and no GPU has
// run it. Forced on this machine's device (EngineOptions::policy, issue 27 item 4), it must bake
// every map exactly as the CPU branch does — the maps are bit-identical across lanes, chunks and
// work-group shapes (invariants_test.cpp), and the CPU branch's maps are the ones the device and
// golden tests hold to the references; hard_cases_test.cpp runs the catalog under the GPU branch
// against the references too.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bake/engine.hpp"
#include "bake/spec.hpp"
#include "bake/work_groups.hpp"
#include "map_checks.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

using nlohmann::json;

const char* const kEveryMap[] = {"normal", "shadowed_normal", "ao",        "bent_normal",
                                 "rnm",    "horizon",         "curvature", "cavity"};

// Every map of the table: the no-scene maps, then a scene with a fixed light (the shadow map),
// a sky band and one bounce (the bounce gather), for one algorithm and border mode.
std::vector<json> specs(const std::string& algorithm, const std::string& borders) {
  json horizon = {{"algorithm", algorithm}, {"directions", 8}};
  if (algorithm == "march") horizon["steps"] = 32;
  json base = {{"quality", "custom"}, {"borders", borders}, {"depth", 0.3}, {"horizon", horizon}};
  json maps = base;
  maps["outputs"] = std::vector<std::string>(std::begin(kEveryMap), std::end(kEveryMap));
  json scene = base;
  scene["outputs"] = {"shadowed_normal", "ao", "shadow"};
  scene["scene"] = {{"lights",
                     {{{"type", "directional"}, {"elevation", 30}, {"azimuth", 45}},
                      {{"type", "directional"}, {"elevation", {0, 90}}}}},
                    {"interreflection", {{"bounces", 1}, {"albedo", 0.5}, {"ao", true}}}};
  return {maps, scene};
}

TEST(LaunchPolicy, GpuBranchBakesEveryMapBitForBitAsTheCpuBranch) {
  Engine cpu("any", EngineOptions{.policy = LaunchPolicy::cpu});
  Engine gpu("any", EngineOptions{.policy = LaunchPolicy::gpu});
  EXPECT_EQ(gpu.lanes(), 1);
  EXPECT_EQ(cpu.lanes(), default_lanes(launch_view(cpu.device_info(), LaunchPolicy::cpu)));
  // Odd sizes: every launch's global size is rounded up past the map (texel groups, sweep
  // groups of the kernel's multiple), and the kernels must return for the padding.
  const HeightField field = test::noise(37, 23, 11);
  int maps = 0;
  for (const char* algorithm : {"sweep", "march"})
    for (const char* borders : {"wrap", "clamp"})
      for (const json& j : specs(algorithm, borders)) {
        SCOPED_TRACE(std::string(algorithm) + " " + borders + " " + j["outputs"].dump());
        const BakeSpec spec = parse_spec(j);
        const BakeOutput a = cpu.bake(field, spec), b = gpu.bake(field, spec);
        // |c| is not bounded by 1 with bounce light (docs/method.md): only finite, ao in [0, 1].
        ASSERT_TRUE(test::maps_are_sound(b.maps, j.contains("scene") ? 2.0 : 1.0));
        EXPECT_EQ(b.lanes, 1);
        ASSERT_EQ(a.maps.size(), b.maps.size());
        for (std::size_t m = 0; m < a.maps.size(); ++m) {
          const std::vector<float>& x = a.maps[m].pixels;
          const std::vector<float>& y = b.maps[m].pixels;
          ASSERT_EQ(x.size(), y.size());
          std::size_t differ = 0;
          double worst = 0;
          for (std::size_t i = 0; i < x.size(); ++i)
            if (x[i] != y[i]) {
              ++differ;
              worst = std::max(worst, std::abs(static_cast<double>(x[i]) - y[i]));
            }
          EXPECT_EQ(differ, 0u) << a.maps[m].name << ": " << differ << " of " << x.size()
                                << " values differ, max " << worst;
          ++maps;
        }
      }
  std::printf("GPU branch on %s: %d maps bit-identical to the CPU branch's (lanes %d vs 1)\n",
              gpu.device_info().id.c_str(), maps, cpu.lanes());
}

// The view the policy functions see: the device's own limits, only the branch forced.
TEST(LaunchPolicy, ForcedViewKeepsTheDevicesLimits) {
  cl::DeviceInfo d;
  d.kind = "cpu";
  d.preferred_float_width = 8;
  d.max_allocation_bytes = std::uint64_t{64} << 20;
  const cl::DeviceInfo g = launch_view(d, LaunchPolicy::gpu);
  EXPECT_EQ(g.kind, "gpu");
  EXPECT_EQ(g.max_allocation_bytes, d.max_allocation_bytes);
  EXPECT_EQ(default_lanes(g), 1);
  EXPECT_EQ(sweep_scratch_bytes(g), std::size_t{32} << 20);  // half the largest allocation
  EXPECT_EQ(launch_view(d, LaunchPolicy::automatic).kind, "cpu");
  d.kind = "gpu";
  EXPECT_EQ(default_lanes(launch_view(d, LaunchPolicy::cpu)), 8);
}

}  // namespace
}  // namespace hbake
