// Two OpenCL implementations, one bake (issue 27 item 1): every map baked on PoCL and on Mesa's
// rusticl (RUSTICL_ENABLE=llvmpipe) from the same heights and spec must agree within the stated
// cross-implementation tolerance (docs/numerics.md, "PoCL and rusticl"); the test prints the
// largest difference per map. Both devices are opened by id in one process, so the comparison
// needs no files. Skipped when either implementation is absent (ctest reports it as skipped).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bake/engine.hpp"
#include "bake/spec.hpp"
#include "cl/devices.hpp"
#include "map_checks.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

using nlohmann::json;

// |PoCL - rusticl| on any value, over max(1, the map's largest |value|) (curvature is in 1/texel
// units and may exceed 1; every other map is within [-1, 1]): half a half-float step at 1, so
// the default (half) EXRs of the two differ by at most one step. Measured: docs/numerics.md.
constexpr double kTolerance = 2.5e-4;

bool has_device(const std::string& id) {
  for (const auto& d : cl::list_devices())
    if (d.id == id) return true;
  return false;
}

struct Case {
  std::string name;
  HeightField field;
  json spec;
};

std::vector<Case> cases() {
  const std::vector<std::string> every_map = {
      "normal", "shadowed_normal", "ao", "bent_normal", "rnm", "horizon", "curvature", "cavity"};
  const json scene = {
      {"lights",
       {{{"type", "directional"}, {"elevation", 30}, {"azimuth", 45}, {"sun_radius", 2}},
        {{"type", "directional"}, {"elevation", {0, 90}}}}},
      {"interreflection", {{"bounces", 1}, {"albedo", 0.5}, {"ao", true}}}};
  auto spec = [](const char* algorithm, const char* borders, double depth) {
    json h = {{"algorithm", algorithm}, {"directions", 16}};
    if (std::string(algorithm) == "march") h["steps"] = 48;
    return json{{"quality", "custom"}, {"borders", borders}, {"depth", depth}, {"horizon", h}};
  };
  std::vector<Case> k;
  // Smooth relief and white noise; sweep and march; wrap and clamp; the scene's maps (the shadow
  // map of a fixed light with a sun disk, a sky band, one bounce) on both algorithms.
  json a = spec("sweep", "wrap", 0.3), b = spec("march", "clamp", 0.3);
  json c = spec("sweep", "clamp", 0.05), d = spec("march", "wrap", 0.05);
  a["outputs"] = b["outputs"] = c["outputs"] = d["outputs"] = every_map;
  json e = spec("sweep", "clamp", 0.3), f = spec("march", "wrap", 0.3);
  e["outputs"] = f["outputs"] = {"shadowed_normal", "ao", "bent_normal", "shadow"};
  e["scene"] = f["scene"] = scene;
  k.push_back({"bumps sweep wrap", test::bumps(72, 56), a});
  k.push_back({"bumps march clamp", test::bumps(72, 56), b});
  k.push_back({"noise sweep clamp", test::noise(61, 47, 7), c});
  k.push_back({"noise march wrap", test::noise(61, 47, 7), d});
  k.push_back({"scene sweep clamp", test::bumps(72, 56), e});
  k.push_back({"scene march wrap", test::noise(61, 47, 7), f});
  return k;
}

TEST(Implementations, RusticlBakesEveryMapAsPoclDoes) {
  if (!has_device("pocl:0") || !has_device("rusticl:0"))
    GTEST_SKIP() << "needs pocl:0 and rusticl:0 (mesa-opencl-icd, RUSTICL_ENABLE=llvmpipe)";
  Engine pocl("pocl:0"), rusticl("rusticl:0");
  EXPECT_EQ(rusticl.device_info().platform, "rusticl");
  struct Worst {
    double diff = 0, scale = 1;
    std::string where;
    std::size_t differing = 0, values = 0;
  };
  std::map<std::string, Worst> worst;
  for (const Case& k : cases()) {
    SCOPED_TRACE(k.name);
    const BakeSpec spec = parse_spec(k.spec);
    const BakeOutput p = pocl.bake(k.field, spec), r = rusticl.bake(k.field, spec);
    EXPECT_EQ(r.device_id, "rusticl:0");
    ASSERT_EQ(p.maps.size(), r.maps.size());
    for (std::size_t m = 0; m < p.maps.size(); ++m) {
      const std::vector<float>& x = p.maps[m].pixels;
      const std::vector<float>& y = r.maps[m].pixels;
      ASSERT_EQ(x.size(), y.size()) << p.maps[m].name;
      double scale = 1, diff = 0;
      std::size_t at = 0, differing = 0;
      for (float v : x) scale = std::max(scale, std::abs(static_cast<double>(v)));
      for (std::size_t i = 0; i < x.size(); ++i) {
        ASSERT_TRUE(std::isfinite(y[i])) << p.maps[m].name << " value " << i;
        const double d = std::abs(static_cast<double>(x[i]) - y[i]);
        if (d > 0) ++differing;
        if (d > diff) diff = d, at = i;
      }
      EXPECT_LE(diff / scale, kTolerance)
          << p.maps[m].name << ": value " << at << " PoCL " << x[at] << " rusticl " << y[at];
      Worst& w = worst[p.maps[m].name];
      w.differing += differing;
      w.values += x.size();
      if (diff / scale >= w.diff / w.scale) w = {diff, scale, k.name, w.differing, w.values};
    }
  }
  for (const auto& [name, w] : worst)
    std::printf("%-16s max |PoCL - rusticl| %.2e (scale %.3g, %s), %zu of %zu values differ\n",
                name.c_str(), w.diff, w.scale, w.where.c_str(), w.differing, w.values);
  std::printf("PoCL: %s %s; rusticl: %s %s\n", pocl.device_info().version.c_str(),
              pocl.device_info().driver_version.c_str(), rusticl.device_info().version.c_str(),
              rusticl.device_info().driver_version.c_str());
}

}  // namespace
}  // namespace hbake
