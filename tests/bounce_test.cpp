// Interreflection (METHOD 7) through the public engine: what a bounce must not change (albedo 0,
// no bounce-taking output, a constant albedo image against the same number), what it must do
// (more light, monotone in the albedo and in the number of bounces), the device pass against
// the CPU reference's exact horizons, and the formula itself against a Monte-Carlo one-bounce
// estimate that uses the exact hit point of every ray instead of a slice's horizon point.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "bake/engine.hpp"
#include "bake/monte_carlo.hpp"
#include "bake/planner.hpp"
#include "bake/reference.hpp"
#include "bake/spec.hpp"
#include "common/error.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

using nlohmann::json;
using Vec3 = reference::Vec3;

json hemisphere_scene(int bounces, const json& albedo, bool ao = true) {
  return {{"lights", json::array({{{"type", "directional"}, {"elevation", {0, 90}}}})},
          {"interreflection", {{"bounces", bounces}, {"albedo", albedo}, {"ao", ao}}}};
}

json spec_json(const std::string& algorithm, int directions, const json& scene,
               const std::string& borders = "wrap", double depth = 0.05) {
  json horizon = {{"algorithm", algorithm}, {"directions", directions}};
  if (algorithm == "march") horizon["steps"] = 96;
  json s = {{"quality", "custom"},
            {"borders", borders},
            {"depth", depth},
            {"horizon", horizon},
            {"format", {{"type", "float"}}},
            {"outputs", {"shadowed_normal", "ao"}}};
  if (!scene.is_null()) s["scene"] = scene;
  return s;
}

// A V-groove across the columns, repeated: h is a triangle wave in [0, 1] with one valley and
// one ridge per tile; depth 0.5 makes its walls 45 degrees (slope 2 depth in texel units).
HeightField vgroove(int w, int h) {
  return test::make_field(w, h, [w](int c, int) {
    const double mid = w / 2.0;
    return static_cast<float>(std::abs(c - mid) / mid);
  });
}

const MapImage& map_named(const BakeOutput& out, const std::string& name) {
  for (const MapImage& m : out.maps)
    if (m.name == name) return m;
  throw std::runtime_error("map " + name + " missing");
}

bool ran(const BakeOutput& out, const std::string& stage) {
  return std::any_of(out.stages.begin(), out.stages.end(),
                     [&](const StageTime& s) { return s.stage == stage; });
}

class BounceTest : public ::testing::Test {
 protected:
  static Engine& engine() {
    static Engine e("cpu");
    return e;
  }
  static BakeOutput bake(const HeightField& f, const json& spec,
                         const HeightField* albedo = nullptr) {
    return engine().bake(f, parse_spec(spec), {}, nullptr, albedo);
  }
};

TEST_F(BounceTest, AlbedoZeroIsNoBounceBitForBit) {
  const HeightField f = test::noise(40, 36, 7);
  for (const std::string algorithm : {"sweep", "march", "exact"}) {
    SCOPED_TRACE(algorithm);
    const int d = algorithm == "exact" ? 24 : 32;
    const BakeOutput none = bake(f, spec_json(algorithm, d, hemisphere_scene(0, 0.5)));
    const BakeOutput zero = bake(f, spec_json(algorithm, d, hemisphere_scene(1, 0.0)));
    EXPECT_FALSE(ran(none, "bounce"));
    EXPECT_TRUE(ran(zero, "bounce"));
    for (const std::string m : {"shadowed_normal", "ao"})
      EXPECT_EQ(map_named(none, m).pixels, map_named(zero, m).pixels) << m;
  }
}

TEST_F(BounceTest, MoreAlbedoAndMoreBouncesGiveMoreLight) {
  const HeightField f = test::noise(48, 40, 11);
  std::vector<BakeOutput> outs;
  for (double rho : {0.0, 0.25, 0.5, 1.0})
    outs.push_back(bake(f, spec_json("sweep", 32, hemisphere_scene(1, rho))));
  outs.push_back(bake(f, spec_json("sweep", 32, hemisphere_scene(2, 1.0))));
  outs.push_back(bake(f, spec_json("sweep", 32, hemisphere_scene(4, 1.0))));
  const std::size_t n = static_cast<std::size_t>(f.width) * f.height;
  for (std::size_t i = 1; i < outs.size(); ++i) {
    const auto& ao0 = map_named(outs[i - 1], "ao").pixels;
    const auto& ao1 = map_named(outs[i], "ao").pixels;
    const auto& c0 = map_named(outs[i - 1], "shadowed_normal").pixels;
    const auto& c1 = map_named(outs[i], "shadowed_normal").pixels;
    double gain = 0.0;
    for (std::size_t t = 0; t < n; ++t) {
      // ao gathers non-negative terms: exactly monotone; c_z up to float rounding.
      ASSERT_GE(ao1[t], ao0[t]) << "step " << i << " texel " << t;
      // (c is held to c . N >= 0, which may move a texel's z by a hair.)
      ASSERT_GE(c1[3 * t + 2], c0[3 * t + 2] - 1e-4f) << "step " << i << " texel " << t;
      // Energy: never above the unoccluded light (|c| may exceed 1 with bounce light: see
      // docs/method.md).
      ASSERT_LE(ao1[t], 1.0f);
      gain += ao1[t] - ao0[t];
    }
    EXPECT_GT(gain / n, 1e-3) << "step " << i << " adds light on average";
  }
}

TEST_F(BounceTest, ConstantAlbedoImageEqualsTheNumber) {
  const HeightField f = test::noise(33, 29, 5);
  const HeightField rho = test::flat(33, 29, 0.6f);
  const BakeOutput number = bake(f, spec_json("sweep", 32, hemisphere_scene(2, 0.6f)));
  const BakeOutput image = bake(f, spec_json("sweep", 32, hemisphere_scene(2, "map")), &rho);
  for (const std::string m : {"shadowed_normal", "ao"})
    EXPECT_EQ(map_named(number, m).pixels, map_named(image, m).pixels) << m;
  // A black half reflects nothing: where every horizon point is black, the bounce adds nothing.
  const HeightField half =
      test::make_field(33, 29, [](int c, int) { return c < 16 ? 0.0f : 1.0f; });
  const BakeOutput dark = bake(f, spec_json("sweep", 32, hemisphere_scene(1, "map")), &half);
  const BakeOutput none = bake(f, spec_json("sweep", 32, hemisphere_scene(0, 0.0)));
  const BakeOutput full = bake(f, spec_json("sweep", 32, hemisphere_scene(1, 1.0)));
  double dark_gain = 0, full_gain = 0;
  const auto& a0 = map_named(none, "ao").pixels;
  for (std::size_t t = 0; t < a0.size(); ++t) {
    dark_gain += map_named(dark, "ao").pixels[t] - a0[t];
    full_gain += map_named(full, "ao").pixels[t] - a0[t];
  }
  EXPECT_GT(dark_gain, 0.2 * full_gain);
  EXPECT_LT(dark_gain, 0.8 * full_gain);
}

TEST_F(BounceTest, AlbedoInputsAreCheckedWithClearErrors) {
  const HeightField f = test::noise(16, 16, 3);
  auto code_of = [&](const json& scene, const HeightField* albedo) {
    try {
      bake(f, spec_json("sweep", 16, scene), albedo);
    } catch (const Error& e) {
      return std::string(error_code_name(e.code())) + " " + e.field() + ": " + e.what();
    }
    return std::string("accepted");
  };
  const HeightField good = test::flat(16, 16, 0.5f), small = test::flat(8, 16, 0.5f);
  HeightField bright = good, nan = good;
  bright.values[17] = 1.5f;
  nan.values[3] = std::nanf("");
  EXPECT_EQ(code_of(hemisphere_scene(1, "map"), &good), "accepted");
  EXPECT_NE(code_of(hemisphere_scene(1, "map"), nullptr)
                .find("invalid_spec scene.interreflection.albedo"),
            std::string::npos);
  EXPECT_NE(
      code_of(hemisphere_scene(1, 0.5), &good).find("invalid_spec scene.interreflection.albedo"),
      std::string::npos);
  EXPECT_NE(code_of(hemisphere_scene(1, "map"), &small).find("invalid_image albedo"),
            std::string::npos);
  EXPECT_NE(code_of(hemisphere_scene(1, "map"), &bright).find("(1, 1)"), std::string::npos);
  EXPECT_NE(code_of(hemisphere_scene(1, "map"), &nan).find("invalid_image albedo"),
            std::string::npos);
  EXPECT_THROW(parse_spec(spec_json("sweep", 16, hemisphere_scene(1, "white"))), Error);
  json bad_ao = spec_json("sweep", 16, hemisphere_scene(1, 0.5));
  bad_ao["scene"]["interreflection"]["ao"] = "yes";
  EXPECT_THROW(parse_spec(bad_ao), Error);
}

TEST_F(BounceTest, OnlyTheMapsThatTakeBounceLightRunIt) {
  const HeightField f = test::noise(24, 24, 9);
  // ao without interreflection.ao: ao stays occlusion; shadowed_normal takes the bounce.
  json s = spec_json("sweep", 16, hemisphere_scene(1, 0.8, false));
  const BakeOutput with = bake(f, s);
  const BakeOutput without = bake(f, spec_json("sweep", 16, hemisphere_scene(0, 0.8, false)));
  EXPECT_TRUE(ran(with, "bounce"));
  EXPECT_EQ(map_named(with, "ao").pixels, map_named(without, "ao").pixels);
  EXPECT_NE(map_named(with, "shadowed_normal").pixels,
            map_named(without, "shadowed_normal").pixels);
  // No output takes bounce light: the stage is planned off and nothing launches.
  s["outputs"] = {"normal", "ao"};
  const BakeOutput normal_ao = bake(f, s);
  EXPECT_FALSE(ran(normal_ao, "bounce"));
  bool explained = false;
  for (const auto& st : normal_ao.plan["stages"])
    if (st["name"] == "bounce") {
      explained = true;
      EXPECT_FALSE(st["runs"].get<bool>());
      EXPECT_NE(st["reason"].get<std::string>().find("no output takes bounce light"),
                std::string::npos);
    }
  EXPECT_TRUE(explained);
  // With the scene's outputs left to it, interreflection.ao adds ao.
  json picked = spec_json("sweep", 16, hemisphere_scene(1, 0.5, true));
  picked.erase("outputs");
  EXPECT_EQ(parse_spec(picked).outputs,
            (std::vector<MapKind>{MapKind::shadowed_normal, MapKind::ao}));
}

TEST_F(BounceTest, NormalYDownFlipsOnlyTheStoredY) {
  const HeightField f = test::noise(20, 20, 13);
  json up = spec_json("sweep", 16, hemisphere_scene(2, 0.7));
  json down = up;
  down["format"]["normal_y"] = "-Y";
  const BakeOutput out_up = bake(f, up), out_down = bake(f, down);
  const auto& a = map_named(out_up, "shadowed_normal").pixels;
  const auto& b = map_named(out_down, "shadowed_normal").pixels;
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) ASSERT_EQ(i % 3 == 1 ? -a[i] : a[i], b[i]) << i;
}

// The bounce term (bounced minus bounce-0) of a bake.
std::vector<double> bounce_term(const BakeOutput& with, const BakeOutput& without,
                                const std::string& map) {
  const auto& a = map_named(with, map).pixels;
  const auto& b = map_named(without, map).pixels;
  std::vector<double> d(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) d[i] = static_cast<double>(a[i]) - b[i];
  return d;
}

double rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s / static_cast<double>(v.size()));
}

// The device's bounce (march for the horizon points) against the CPU reference's (exact
// horizons, the same D), on the groove and on noise, one and two bounces.
TEST_F(BounceTest, DeviceBounceMatchesTheReference) {
  struct Case {
    const char* name;
    HeightField field;
    double depth;
    // rms(device term - reference term) / rms(reference term), measured (sweep / march, one and
    // two bounces): groove 1.2 / 0.8 % and 1.1 / 0.8 %. White noise is the worst case for a
    // sampled search (the march's points land up to a step from the exact ones, and c changes
    // completely within a texel): 15 / 8 % and 18 / 8 %.
    double tolerance;
  };
  const std::vector<Case> cases = {{"vgroove", vgroove(32, 24), 0.5, 0.03},
                                   {"noise", test::noise(32, 28, 21), 0.05, 0.25}};
  for (const Case& c : cases) {
    for (int bounces : {1, 2}) {
      for (const std::string algorithm : {"sweep", "march"}) {
        SCOPED_TRACE(std::string(c.name) + " " + algorithm + " bounces " + std::to_string(bounces));
        auto spec = [&](const std::string& a, int b) {
          return spec_json(a, 32, hemisphere_scene(b, 0.8), "wrap", c.depth);
        };
        const BakeOutput dev0 = bake(c.field, spec(algorithm, 0));
        const BakeOutput ref0 = bake(c.field, spec("exact", 0));
        const auto dev =
            bounce_term(bake(c.field, spec(algorithm, bounces)), dev0, "shadowed_normal");
        const auto ref =
            bounce_term(bake(c.field, spec("exact", bounces)), ref0, "shadowed_normal");
        // The bake's own error before any bounce (its horizons against the exact ones).
        const auto own = bounce_term(dev0, ref0, "shadowed_normal");
        std::vector<double> diff(dev.size());
        for (std::size_t i = 0; i < dev.size(); ++i) diff[i] = dev[i] - ref[i];
        const double scale = rms(ref);
        std::printf(
            "[bounce] %s %s bounces %d: term rms %.4f, device - reference rms %.2e, "
            "bounce-0 device - reference rms %.2e\n",
            c.name, algorithm.c_str(), bounces, scale, rms(diff), rms(own));
        EXPECT_GT(scale, 0.01);
        EXPECT_LT(rms(diff), c.tolerance * scale);
      }
    }
  }
}

// METHOD 7's formula (each slice's light from its horizon point) against a Monte-Carlo one
// bounce (each ray's light from the point it actually hits): the same bounce-0 maps feed both.
TEST_F(BounceTest, OneBounceAgreesWithMonteCarlo) {
  struct Case {
    const char* name;
    HeightField field;
    double depth;
    std::vector<std::pair<int, int>> texels;
    // |formula - MC| / |MC| on the z component and ao, per texel (plus 4 standard errors):
    // measured at most 11 % (the groove's walls: one point per slice stands for a wall whose
    // light changes with height) and 7 % (noise). METHOD 7's horizon point itself was 45 %
    // over on the groove's walls.
    double tolerance;
  };
  const std::vector<Case> cases = {
      {"vgroove", vgroove(32, 8), 0.5, {{16, 4}, {13, 4}, {10, 4}, {20, 4}}, 0.15},
      {"noise",
       test::noise(24, 24, 21),
       0.05,
       {{3, 5}, {12, 12}, {20, 7}, {7, 18}, {15, 2}},
       0.15}};
  const double rho = 0.8;
  for (const Case& c : cases) {
    const json spec = spec_json("exact", 256, hemisphere_scene(1, rho), "wrap", c.depth);
    const BakeOutput zero =
        bake(c.field, spec_json("exact", 256, hemisphere_scene(0, rho), "wrap", c.depth));
    const BakeOutput one = bake(c.field, spec);
    const auto dc = bounce_term(one, zero, "shadowed_normal");
    const auto dao = bounce_term(one, zero, "ao");
    const MapImage& c0 = map_named(zero, "shadowed_normal");
    const MapImage& ao0 = map_named(zero, "ao");
    const int w = c.field.width, h = c.field.height;
    auto bilinear = [&](const MapImage& m, int ch, double x, double y) {
      const double fx = std::floor(x), fy = std::floor(y);
      const double wx = x - fx, wy = y - fy;
      auto at = [&](long long col, long long row) {
        col = ((col % w) + w) % w;
        row = ((row % h) + h) % h;
        return static_cast<double>(
            m.pixels[(static_cast<std::size_t>(row) * w + col) * m.channels() + ch]);
      };
      const auto i = static_cast<long long>(fx), j = static_cast<long long>(fy);
      return (at(i, j) * (1 - wx) + at(i + 1, j) * wx) * (1 - wy) +
             (at(i, j + 1) * (1 - wx) + at(i + 1, j + 1) * wx) * wy;
    };
    reference::Options opt;
    opt.borders = Borders::wrap;
    opt.depth = c.depth;
    for (auto [col, row] : c.texels) {
      SCOPED_TRACE(std::string(c.name) + " texel " + std::to_string(col) + "," +
                   std::to_string(row));
      const monte_carlo::Estimate mc = monte_carlo::bounce_term(
          c.field, opt, col, row, 40000, 1234 + col * 31 + row, rho,
          [&](double x, double y) {
            return Vec3{bilinear(c0, 0, x, y), bilinear(c0, 1, x, y), bilinear(c0, 2, x, y)};
          },
          [&](double x, double y) { return bilinear(ao0, 0, x, y); });
      const std::size_t t = static_cast<std::size_t>(row) * w + col;
      std::printf(
          "[bounce-mc] %s (%d,%d): c_z formula %.4f MC %.4f±%.4f; ao formula %.4f MC %.4f±%.4f\n",
          c.name, col, row, dc[3 * t + 2], mc.shadowed_normal[2], mc.shadowed_normal_stderr[2],
          dao[t], mc.ao, mc.ao_stderr);
      EXPECT_NEAR(dc[3 * t + 2], mc.shadowed_normal[2],
                  c.tolerance * std::abs(mc.shadowed_normal[2]) + 4 * mc.shadowed_normal_stderr[2]);
      EXPECT_NEAR(dao[t], mc.ao, c.tolerance * mc.ao + 4 * mc.ao_stderr);
    }
  }
}

}  // namespace
}  // namespace hbake
