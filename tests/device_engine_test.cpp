// Engine behaviour a user relies on: the planner runs only what the outputs need, chunking and
// lane packing do not change results, wrap output has no seam, normal_y flips only y, and a
// cancel stops the bake within a chunk.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <stdexcept>

#include "bake/device_fit.hpp"
#include "bake/engine.hpp"
#include "bake/kernel_set.hpp"
#include "bake/reference.hpp"
#include "bake/rnm_basis.hpp"
#include "cancel_check.hpp"
#include "common/error.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

BakeSpec spec_with(std::vector<MapKind> outputs, Borders b = Borders::wrap, int d = 16) {
  BakeSpec s;
  s.outputs = std::move(outputs);
  s.borders = b;
  s.depth = 0.1;
  s.quality = Quality::custom;
  s.horizon.algorithm = Algorithm::march;  // chunking, lanes and cancel below are the march's
  s.horizon.directions = d;
  s.horizon.steps = 32;
  return s;
}

const std::vector<MapKind> kAll = {MapKind::normal, MapKind::shadowed_normal, MapKind::ao,
                                   MapKind::bent_normal, MapKind::horizon};

bool ran(const BakeOutput& out, const std::string& stage) {
  for (const auto& s : out.stages)
    if (s.stage == stage) return true;
  return false;
}

TEST(Engine, NormalOnlyBakeRunsNoHorizonKernel) {
  Engine engine;
  const auto out = engine.bake(test::bumps(48, 32), spec_with({MapKind::normal}));
  EXPECT_FALSE(ran(out, "horizon_integrate"));
  EXPECT_FALSE(ran(out, "horizon_map"));
  EXPECT_TRUE(ran(out, "normals"));
  EXPECT_EQ(out.chunks, 0);
  ASSERT_EQ(out.maps.size(), 1u);
  EXPECT_EQ(out.maps[0].name, "normal");
}

const MapImage& map_of(const BakeOutput& out, const std::string& name) {
  for (const auto& m : out.maps)
    if (m.name == name) return m;
  throw std::runtime_error("no map " + name);
}

BakeSpec with_scene(BakeSpec s, const nlohmann::json& scene) {
  s.scene = parse_scene(scene, "scene");
  return s;
}

// METHOD 9: lights all above the map's steepest slope cannot be shadowed: the plan skips the
// horizon stage, no kernel of it is launched, and shadowed_normal is the normal bit for bit.
TEST(Engine, SceneThatNothingCanShadowLaunchesNoHorizonKernel) {
  Engine engine;
  const BakeSpec s = with_scene(spec_with({MapKind::shadowed_normal, MapKind::normal}),
                                {{"lights", {{{"type", "directional"}, {"elevation", {50, 90}}}}}});
  BakeSpec low = s;
  low.depth = 0.002;  // bumps at 48 texels: steepest slope well below tan 50
  const auto out = engine.bake(test::bumps(48, 32), low);
  EXPECT_FALSE(ran(out, "horizon_integrate"));
  EXPECT_EQ(out.chunks, 0);
  EXPECT_EQ(map_of(out, "shadowed_normal").pixels, map_of(out, "normal").pixels);
  // Deeper, the same scene needs the search.
  BakeSpec deep = s;
  deep.depth = 0.3;
  const auto searched = engine.bake(test::bumps(48, 32), deep);
  EXPECT_TRUE(ran(searched, "horizon_integrate"));
  EXPECT_GT(searched.chunks, 0);
  EXPECT_NE(map_of(searched, "shadowed_normal").pixels, map_of(searched, "normal").pixels);
}

// The engine runs the plan it is given (a job's, made at submission) and plans nothing again: a
// plan that knows its surface is baked as it says, even where these heights would allow the
// skip; a plan made without the heights is refined by them, as the submission would have.
TEST(Engine, BakesThePlanItIsGiven) {
  Engine engine;
  BakeSpec s = with_scene(spec_with({MapKind::shadowed_normal, MapKind::normal}),
                          {{"lights", {{{"type", "directional"}, {"elevation", {50, 90}}}}}});
  s.depth = 0.002;  // the skip is possible on these bumps
  const HeightField field = test::bumps(48, 32);
  const Plan submitted = plan_job(field, s);
  ASSERT_TRUE(submitted.no_shadow);
  const auto carried = engine.bake(field, s, submitted);
  EXPECT_FALSE(ran(carried, "horizon_integrate"));
  const auto refined = engine.bake(field, s, plan_bake(s));
  EXPECT_FALSE(ran(refined, "horizon_integrate"));
  EXPECT_EQ(map_of(refined, "shadowed_normal").pixels, map_of(carried, "shadowed_normal").pixels);

  const Plan searching = plan_bake(s, SurfaceFacts{5.0});  // made for a steeper map
  const auto searched = engine.bake(field, s, searching);
  EXPECT_TRUE(ran(searched, "horizon_integrate"));
  EXPECT_GT(searched.chunks, 0);
}

// The scene-aware fit leaves an unoccluded texel its normal exactly (a tilted plane, clamp),
// and a scene covering the whole hemisphere is the seed's bake bit for bit, for both device
// algorithms.
TEST(Engine, SceneFitKeepsUnoccludedNormalsAndTheWholeHemisphereIsTheSeed) {
  Engine engine;
  for (Algorithm a : {Algorithm::march, Algorithm::sweep}) {
    BakeSpec s = spec_with({MapKind::shadowed_normal, MapKind::normal}, Borders::clamp);
    s.horizon.algorithm = a;
    const BakeSpec band = with_scene(
        s,
        {{"lights", {{{"type", "directional"}, {"elevation", {25, 70}}, {"azimuth", {90, 270}}}}}});
    ASSERT_TRUE(band.uses_scene_projection());
    const auto out = engine.bake(test::plane(40, 24, 0.1f, 0.004f, -0.003f), band);
    const auto& c = map_of(out, "shadowed_normal").pixels;
    const auto& n = map_of(out, "normal").pixels;
    for (std::size_t i = 0; i < c.size(); ++i) ASSERT_EQ(c[i], n[i]) << i;

    const BakeSpec whole = with_scene(
        s, {{"lights", {{{"type", "directional"}, {"elevation", {0, 90}}, {"weight", 2}}}}});
    EXPECT_FALSE(whole.uses_scene_projection());
    const auto noise = test::noise(40, 24, 7);
    EXPECT_EQ(map_of(engine.bake(noise, whole), "shadowed_normal").pixels,
              map_of(engine.bake(noise, s), "shadowed_normal").pixels);
  }
}

// Issue 12: what a bake computes travels as kernel arguments, so once a device has built its
// programs a new output set, map size or border mode compiles nothing (the program cache gets
// no new binary), and the first job of a new kind does not pay a build.
TEST(Engine, NewOutputSetsAndSizesBuildNoProgram) {
  const std::filesystem::path cache =
      std::filesystem::temp_directory_path() / ("hbake-cache-test-" + std::to_string(::getpid()));
  std::filesystem::remove_all(cache);
  ASSERT_EQ(::setenv("HBAKE_CACHE_DIR", cache.c_str(), 1), 0);
  const auto binaries = [&] {
    std::size_t n = 0;
    for (const auto& e : std::filesystem::directory_iterator(cache))
      n += e.path().extension() == ".bin" ? 1 : 0;
    return n;
  };
  Engine engine;
  engine.bake(test::bumps(48, 32), spec_with({MapKind::shadowed_normal, MapKind::ao}));
  const std::size_t built = binaries();
  EXPECT_GT(built, 0u);
  BakeSpec other = spec_with({MapKind::normal, MapKind::bent_normal, MapKind::rnm, MapKind::ao},
                             Borders::clamp, 24);
  other.bent_weighting = BentWeighting::uniform;
  const auto out = engine.bake(test::noise(80, 56, 3), other);
  EXPECT_EQ(binaries(), built) << "a new output set, size or border mode compiled a program";
  EXPECT_EQ(out.maps.size(), 4u);
  ::unsetenv("HBAKE_CACHE_DIR");
  std::filesystem::remove_all(cache);
}

// PoCL compiles a work-group function per (kernel, work-group size, grid class) the first time it
// meets one, into POCL_CACHE_DIR (a folder "<x>-<y>-<z>-goffs0[-smallgrid]" each; "smallgrid":
// the widest dimension under 65,536 work-items). The engine's launches use fixed work-group sizes
// on CPUs (work_groups.hpp texel_launch), so once a small and a larger map have been baked, maps
// of sizes it has not seen, with other output sets and borders, compile nothing. (With the
// runtime choosing, 48 and 80 texels wide gave groups of 48 and 80: new folders each time.)
TEST(Engine, NewMapSizesCompileNoWorkGroupVariant) {
  const std::filesystem::path cache =
      std::filesystem::temp_directory_path() / ("hbake-pocl-test-" + std::to_string(::getpid()));
  std::filesystem::remove_all(cache);
  std::filesystem::create_directories(cache);
  // Read when PoCL starts: this test's process opens no device before it.
  ASSERT_EQ(::setenv("POCL_CACHE_DIR", cache.c_str(), 1), 0);
  const auto variants = [&] {
    std::size_t n = 0;
    for (const auto& e : std::filesystem::recursive_directory_iterator(cache))
      n += e.is_directory() && e.path().filename().string().find("-goffs") != std::string::npos;
    return n;
  };
  Engine engine;
  if (engine.device_info().platform.find("Portable Computing Language") == std::string::npos)
    GTEST_SKIP() << "not PoCL: " << engine.device_info().platform;
  const BakeSpec usual = spec_with({MapKind::shadowed_normal, MapKind::ao});
  engine.bake(test::bumps(48, 32), usual);
  engine.bake(test::bumps(160, 130), usual);  // slot planes past 65,536 floats: large grids
  const std::size_t first = variants();
  if (first == 0) GTEST_SKIP() << "PoCL was started before this test set POCL_CACHE_DIR";
  BakeSpec other = spec_with({MapKind::normal, MapKind::bent_normal, MapKind::ao}, Borders::clamp);
  engine.bake(test::noise(80, 56, 3), other);
  engine.bake(test::noise(131, 77, 4), usual);
  engine.bake(test::noise(257, 33, 5), other);
  EXPECT_EQ(variants(), first) << "a new map size compiled work-group functions";
  std::filesystem::remove_all(cache);
}

TEST(Engine, MapsComeBackInTheOrderRequested) {
  Engine engine;
  const auto out =
      engine.bake(test::bumps(16, 16), spec_with({MapKind::ao, MapKind::horizon, MapKind::normal}));
  ASSERT_EQ(out.maps.size(), 3u);
  EXPECT_EQ(out.maps[0].name, "ao");
  EXPECT_EQ(out.maps[0].channels(), 1);
  EXPECT_EQ(out.maps[1].name, "horizon");
  EXPECT_EQ(out.maps[1].channels(), 8);
  EXPECT_EQ(out.maps[2].name, "normal");
  EXPECT_TRUE(ran(out, "horizon_integrate"));
}

TEST(Engine, NormalYFlipsOnlyY) {
  Engine engine;
  BakeSpec up = spec_with(kAll);
  BakeSpec down = up;
  down.format.normal_y_down = true;
  const HeightField f = test::noise(24, 16, 5);
  const auto a = engine.bake(f, up), b = engine.bake(f, down);
  for (std::size_t m = 0; m < a.maps.size(); ++m) {
    const auto& pa = a.maps[m].pixels;
    const auto& pb = b.maps[m].pixels;
    const bool vector = a.maps[m].channels() == 3;
    for (std::size_t i = 0; i < pa.size(); ++i) {
      const bool y = vector && i % 3 == 1;
      ASSERT_EQ(pb[i], y ? -pa[i] : pa[i]) << a.maps[m].name << " value " << i;
    }
  }
}

// With wrap borders a texel's result depends only on its neighbourhood modulo the size, so
// baking a cyclically shifted map gives the shifted maps: there is no seam anywhere.
TEST(Engine, WrapOutputIsSeamless) {
  Engine engine;
  const int w = 48, h = 32, sx = 20, sy = 13;
  const HeightField f = test::noise(w, h, 77);
  const HeightField g =
      test::make_field(w, h, [&](int c, int r) { return f.at((c + sx) % w, (r + sy) % h); });
  const BakeSpec s = spec_with(kAll);
  const auto a = engine.bake(f, s), b = engine.bake(g, s);
  for (std::size_t m = 0; m < a.maps.size(); ++m) {
    const int ch = a.maps[m].channels();
    double worst = 0;
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c)
        for (int k = 0; k < ch; ++k) {
          const float va = a.maps[m].pixels[((r + sy) % h * w + (c + sx) % w) * ch + k];
          const float vb = b.maps[m].pixels[(r * w + c) * ch + k];
          worst = std::max(worst, static_cast<double>(std::abs(va - vb)));
        }
    // Only float rounding of sample positions differs (x = col + t cos(phi) at other cols).
    EXPECT_LT(worst, 2e-4) << a.maps[m].name;
  }
}

TEST(Engine, LanePackedAndScalarMarchAgree) {
  const HeightField f = test::noise(37, 23, 3);  // width not a multiple of any lane count
  for (Borders b : {Borders::wrap, Borders::clamp}) {
    const BakeSpec s = spec_with(kAll, b);
    Engine scalar("any", {1, 0});
    const auto ref = scalar.bake(f, s);
    for (int lanes : {4, 8, 16}) {
      Engine packed("any", {lanes, 0});
      const auto out = packed.bake(f, s);
      for (std::size_t m = 0; m < ref.maps.size(); ++m)
        for (std::size_t i = 0; i < ref.maps[m].pixels.size(); ++i)
          ASSERT_NEAR(out.maps[m].pixels[i], ref.maps[m].pixels[i], 1e-5)
              << ref.maps[m].name << " lanes " << lanes << " value " << i;
    }
  }
}

TEST(Engine, ChunkingDoesNotChangeResults) {
  const HeightField f = test::bumps(40, 30);
  const BakeSpec s = spec_with(kAll);
  Engine whole("any", {0, 1'000'000'000});
  Engine rows("any", {0, 40 * 32 * 16 * 3});  // bands of 3 rows, all directions at once
  Engine batches("any", {0, 40 * 32 * 5});    // one row, 5 directions per launch
  const auto a = whole.bake(f, s), b = rows.bake(f, s), c = batches.bake(f, s);
  EXPECT_GT(b.chunks, a.chunks);
  EXPECT_GT(c.chunks, b.chunks);
  for (std::size_t m = 0; m < a.maps.size(); ++m) {
    EXPECT_EQ(a.maps[m].pixels, b.maps[m].pixels) << a.maps[m].name;  // bit-identical
    for (std::size_t i = 0; i < a.maps[m].pixels.size(); ++i)
      // Direction batches sum in another order: float rounding only.
      ASSERT_NEAR(a.maps[m].pixels[i], c.maps[m].pixels[i], 1e-6) << a.maps[m].name;
  }
}

// Canceled from the progress callback once the first chunk is done, the march stops before
// enqueueing another (two chunks stay in flight) with Error(canceled) and returns no maps.
TEST(Engine, CancelStopsWithinAChunk) {
  Engine engine("any", {0, 128 * 64 * 8 * 4});  // bands of one row, 32 directions: 256 chunks
  BakeSpec s = spec_with({MapKind::shadowed_normal, MapKind::ao}, Borders::wrap, 64);
  s.horizon.steps = 64;
  test::expect_cancel_within_a_chunk(engine, test::noise(128, 128, 1), s, 2);
}

TEST(Engine, HorizonMapOfAFlatMap) {
  Engine engine;
  BakeSpec s = spec_with({MapKind::horizon}, Borders::wrap);
  s.horizon.map_azimuths = 4;
  const auto wrap = engine.bake(test::flat(9, 7), s);
  for (float v : wrap.maps[0].pixels) ASSERT_EQ(v, 0.0f);  // level horizon everywhere
  s.borders = Borders::clamp;
  const auto clamp = engine.bake(test::flat(9, 7), s);
  const auto& p = clamp.maps[0].pixels;
  // Azimuth 0 is +x: the rightmost column has no sample that way (-1 = -90 degrees).
  for (int r = 0; r < 7; ++r) {
    EXPECT_EQ(p[(r * 9 + 8) * 4 + 0], -1.0f);
    EXPECT_EQ(p[(r * 9 + 3) * 4 + 0], 0.0f);
  }
  // Azimuth 1 is +y, up the image: row 0 has nothing above it.
  for (int c = 0; c < 9; ++c) EXPECT_EQ(p[(0 * 9 + c) * 4 + 1], -1.0f);
}

TEST(Engine, TinyAndThinMapsBake) {
  Engine engine;
  for (auto [w, h] : {std::pair{1, 1}, {1, 7}, {7, 1}, {3, 5}})
    for (Borders b : {Borders::wrap, Borders::clamp}) {
      const auto out = engine.bake(test::noise(w, h, 11), spec_with(kAll, b));
      for (const auto& m : out.maps)
        for (float v : m.pixels) ASSERT_TRUE(std::isfinite(v)) << m.name << " " << w << "x" << h;
      const auto& ao = out.maps[2].pixels;
      for (float v : ao) {
        EXPECT_GE(v, 0.0f);
        EXPECT_LE(v, 1.0f);
      }
    }
}

TEST(Engine, RejectsAnEmptyField) {
  Engine engine;
  HeightField f;
  try {
    engine.bake(f, spec_with(kAll));
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::invalid_image);
  }
}

}  // namespace
}  // namespace hbake

namespace hbake {
namespace {

// quality "reference" runs the CPU reference (exact horizons, double) through the same engine
// API: its maps are the reference's values, rounded to float.
TEST(Engine, ReferenceQualityIsTheCpuReference) {
  Engine engine;
  BakeSpec s = spec_with(kAll, Borders::clamp, 64);
  s.horizon.algorithm = Algorithm::exact;
  const HeightField f = test::noise(12, 9, 21);
  const auto out = engine.bake(f, s);
  EXPECT_EQ(out.device_id, "cpu-reference");
  reference::Options opt;
  opt.borders = Borders::clamp;
  opt.depth = s.depth;
  opt.directions = 64;
  const auto ref = reference::bake_all(f, opt);
  for (std::size_t i = 0; i < ref.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      ASSERT_FLOAT_EQ(out.maps[0].pixels[3 * i + a], static_cast<float>(ref[i].normal[a]));
      ASSERT_FLOAT_EQ(out.maps[1].pixels[3 * i + a], static_cast<float>(ref[i].shadowed_normal[a]));
      ASSERT_FLOAT_EQ(out.maps[3].pixels[3 * i + a], static_cast<float>(ref[i].bent_cosine[a]));
    }
    ASSERT_FLOAT_EQ(out.maps[2].pixels[i], static_cast<float>(ref[i].ao));
  }
}

}  // namespace
}  // namespace hbake

namespace hbake {
namespace {

// The horizon map comes from the job's own horizon pass (one visibility pass feeds every map),
// so it is as good as the job's horizons: compared with the reference's exact horizons at the
// map's azimuths 360 j / K, as sin(elevation). Stated tolerances (max, mean |delta sin|): exact
// 1e-6 (the same code in double); sweep, exact on each line, off only where a texel between two
// lines takes its horizon from theirs (SWEEP_SAMPLING 3); march, samples along the ray (64 steps
// here) that can miss the exact supremum between them (docs/numerics.md).
struct HorizonCase {
  Algorithm algorithm;
  double max, mean;
};

class HorizonMap : public ::testing::TestWithParam<HorizonCase> {};

TEST_P(HorizonMap, EqualsTheJobsExactHorizons) {
  const HorizonCase hc = GetParam();
  // Smooth relief plus a little per-texel roughness (white noise alone defeats any march: its
  // highest point is usually within the first texel, between two march samples).
  const HeightField bumps = test::bumps(48, 40), rough = test::noise(48, 40, 11);
  HeightField f = bumps;
  for (std::size_t i = 0; i < f.values.size(); ++i) f.values[i] += 0.05f * rough.values[i];
  for (Borders b : {Borders::wrap, Borders::clamp}) {
    BakeSpec s;
    s.outputs = {MapKind::horizon, MapKind::ao};
    s.horizon.algorithm = hc.algorithm;
    s.horizon.directions = 8;
    s.horizon.map_azimuths = 8;
    s.borders = b;
    s.depth = 0.1;
    Engine engine;
    const BakeOutput out = engine.bake(f, s);
    const MapImage& m = out.maps.front();
    ASSERT_EQ(m.name, "horizon");
    reference::Options opt;
    opt.borders = b;
    opt.depth = s.depth;
    const reference::PreparedMap map(f, opt);
    double worst = 0.0, sum = 0.0;
    int n = 0;
    for (int r = 0; r < f.height; ++r)
      for (int c = 0; c < f.width; ++c)
        for (int j = 0; j < 8; ++j) {
          const double t = reference::horizon_slope(map, c, r, 2.0 * std::numbers::pi * j / 8);
          const double want = std::isinf(t) ? -1.0 : t / std::sqrt(1.0 + t * t);
          const double d =
              std::abs(m.pixels[(static_cast<std::size_t>(r) * f.width + c) * 8 + j] - want);
          worst = std::max(worst, d);
          sum += d;
          ++n;
        }
    EXPECT_LE(worst, hc.max) << algorithm_name(hc.algorithm) << " wrap " << (b == Borders::wrap);
    EXPECT_LE(sum / n, hc.mean) << algorithm_name(hc.algorithm) << " wrap " << (b == Borders::wrap);
    std::printf("horizon map %s %s: max %.3g mean %.3g\n", algorithm_name(hc.algorithm),
                b == Borders::wrap ? "wrap" : "clamp", worst, sum / n);
  }
}

INSTANTIATE_TEST_SUITE_P(EveryAlgorithm, HorizonMap,
                         // Measured (max, mean): sweep 0.041, 3.5e-4; march 0.20, 0.010.
                         ::testing::Values(HorizonCase{Algorithm::sweep, 0.06, 1e-3},
                                           HorizonCase{Algorithm::march, 0.3, 0.02},
                                           HorizonCase{Algorithm::exact, 1e-6, 1e-7}),
                         [](const auto& info) { return algorithm_name(info.param.algorithm); });

// The cost model's memory estimate covers what the engine allocates on the device, and not by
// much more (it once counted 3/1/3 accumulator planes where the engine allocates 6/2/6); the same
// for its largest single buffer, which decides whether a device can take the bake at all.
TEST(Engine, MemoryEstimateMatchesTheAllocation) {
  Engine engine;
  const HeightField f = test::noise(96, 64, 3);
  std::vector<BakeSpec> specs;
  for (Algorithm a : {Algorithm::sweep, Algorithm::march}) {
    BakeSpec s;
    s.horizon.algorithm = a;
    s.horizon.directions = 8;
    s.outputs = {MapKind::normal, MapKind::shadowed_normal, MapKind::ao,       MapKind::bent_normal,
                 MapKind::rnm,    MapKind::horizon,         MapKind::curvature};
    specs.push_back(s);
    s.bent_weighting = BentWeighting::uniform;
    s.outputs = {MapKind::ao, MapKind::bent_normal};
    specs.push_back(s);
    s.outputs = {MapKind::ao};
    specs.push_back(s);
    // A surface map's own buffer coexists with the pass's (the horizon phase's peak).
    s.outputs = {MapKind::normal, MapKind::ao, MapKind::curvature};
    specs.push_back(s);
  }
  // A bounded search (every light above 30°: the march's per-texel limits) and a bounce.
  specs.push_back(parse_spec(nlohmann::json{
      {"horizon", {{"algorithm", "march"}, {"directions", 8}}},
      {"outputs", {"shadowed_normal"}},
      {"scene", {{"lights", {{{"type", "directional"}, {"elevation", {30, 90}}}}}}}}));
  specs.push_back(parse_spec(
      nlohmann::json{{"horizon", {{"algorithm", "sweep"}, {"directions", 8}}},
                     {"outputs", {"shadowed_normal", "ao"}},
                     {"scene",
                      {{"lights", {{{"type", "directional"}, {"elevation", {0, 90}}}}},
                       {"interreflection", {{"bounces", 1}, {"albedo", 0.5}, {"ao", true}}}}}}));
  for (const BakeSpec& s : specs) {
    const BakeOutput out = engine.bake(f, s);
    const CostEstimate e = engine.estimate(s, plan_bake(s), f.width, f.height);
    EXPECT_GE(e.device_bytes, out.device_bytes) << s.to_json().dump();
    EXPECT_LE(e.device_bytes, out.device_bytes * 11 / 10) << s.to_json().dump();
    EXPECT_GE(e.largest_buffer_bytes, out.largest_buffer_bytes) << s.to_json().dump();
    EXPECT_LE(e.largest_buffer_bytes, out.largest_buffer_bytes * 11 / 10) << s.to_json().dump();
  }
}

// A bake the device cannot hold is refused before any work, with what it needs and what the
// device has; one that fits bakes.
TEST(Engine, ABakeTooLargeForTheDeviceIsRefusedBeforeAnyWork) {
  Engine engine;
  BakeSpec s;
  s.outputs = {MapKind::horizon};  // 32 floats a texel in one buffer
  s.horizon.map_azimuths = 32;
  const int side = 32768;
  const CostEstimate e = engine.estimate(s, plan_bake(s), side, side);
  ASSERT_GT(e.largest_buffer_bytes, engine.device_info().max_allocation_bytes)
      << "a 32768² horizon map should exceed any device's largest buffer";
  try {
    engine.check_fits(s, plan_bake(s), side, side);
    FAIL() << "a bake over the device's largest buffer was not refused";
  } catch (const Error& err) {
    EXPECT_EQ(err.code(), ErrorCode::image_too_large);
    const std::string what = err.what();
    EXPECT_NE(what.find("32768x32768"), std::string::npos) << what;
    EXPECT_NE(what.find(engine.device_info().id), std::string::npos) << what;
    EXPECT_NE(what.find(human_bytes(e.largest_buffer_bytes)), std::string::npos) << what;
    EXPECT_NE(what.find(human_bytes(engine.device_info().max_allocation_bytes)), std::string::npos)
        << what;
  }
  EXPECT_NO_THROW(engine.check_fits(s, plan_bake(s), 256, 256));
}

}  // namespace
}  // namespace hbake

namespace hbake {
namespace {

// A kernel's host-side argument list is checked against the compiled kernel when it is built:
// a signature changed on one side only is an error naming the kernel, not a silent bad bind.
TEST(KernelSet, ArgumentCountIsCheckedAtBuild) {
  cl::Device device = cl::Device::open("any");
  const std::string options = "-DLANES=1" + rnm_basis_options();
  EXPECT_NO_THROW(kernels::build<kernels::Normals>(device, kernels::kNormals, options));
  try {
    kernels::build<kernels::Typed<HbGrid, cl::Buffer>>(device, kernels::kNormals, options);
    ADD_FAILURE() << "a 2-argument binding of compute_normals was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::internal);
    EXPECT_NE(std::string(e.what()).find("compute_normals"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace hbake
