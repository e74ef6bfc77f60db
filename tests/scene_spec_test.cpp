// Scenes (METHOD 9) without a device: spec "scene" validation (every error names its field),
// the outputs a scene implies, the normalised round trip; and the projection of
// bake/scene.hpp against the method's definitions (M, A, C, the per-azimuth bands), checked by
// closed forms worked out here and by independent quadrature (scene_oracle.hpp), and, combined
// with the reference's exact horizons, against a brute-force least-squares fit with ray-cast
// visibility.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <thread>
#include <vector>

#include "bake/reference.hpp"
#include "bake/scene.hpp"
#include "bake/spec.hpp"
#include "common/error.hpp"
#include "scene_oracle.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

using nlohmann::json;
using test::kPi;
using test::kRad;
using test::Mat3;
using test::Vec3;

json directional(json elevation, json azimuth = nullptr, json weight = nullptr) {
  json l = {{"type", "directional"}, {"elevation", elevation}};
  if (!azimuth.is_null()) l["azimuth"] = azimuth;
  if (!weight.is_null()) l["weight"] = weight;
  return l;
}

json scene_of(const std::vector<json>& lights, const json& extra = json::object()) {
  json s = json::object();
  s["lights"] = json::array();
  for (const json& l : lights) s["lights"].push_back(l);
  for (const auto& [k, v] : extra.items()) s[k] = v;
  return s;
}

// The field of the error parse_spec gives; fails the test when it accepts the spec.
std::string error_field(const json& spec) {
  try {
    const BakeSpec s = parse_spec(spec);
    ADD_FAILURE() << "accepted " << spec.dump();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::invalid_spec) << spec.dump();
    return e.field();
  }
  return {};
}

// The error names `field`: exactly, or one of its elements or members ("...elevation[1]").
::testing::AssertionResult names(const std::string& actual, const std::string& field) {
  if (actual == field || actual.rfind(field + "[", 0) == 0 || actual.rfind(field + ".", 0) == 0)
    return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "error field '" << actual << "', expected '" << field << "'";
}

void expect_refused(const json& scene, const std::string& field) {
  const json spec = {{"scene", scene}};
  EXPECT_TRUE(names(error_field(spec), field)) << scene.dump();
}

void expect_accepted(const json& scene) {
  try {
    const BakeSpec s = parse_spec(json{{"scene", scene}});
    EXPECT_TRUE(s.scene.has_value());
  } catch (const Error& e) {
    ADD_FAILURE() << "refused " << scene.dump() << ": " << e.what();
  }
}

// --- spec "scene" -----------------------------------------------------------------------------

TEST(SceneSpec, ErrorsNameTheField) {
  const json band = directional({25, 70}, {90, 270});
  expect_refused(json(3), "scene");
  expect_refused(json::array(), "scene");
  expect_refused(json::object(), "scene.lights");
  expect_refused(json{{"lights", json::array()}}, "scene.lights");
  expect_refused(json{{"lights", "sun"}}, "scene.lights");
  expect_refused(scene_of({json(1)}), "scene.lights[0]");
  expect_refused(scene_of({json{{"elevation", 30}}}), "scene.lights[0].type");
  expect_refused(scene_of({band, json{{"type", "point"}, {"elevation", 30}}}),
                 "scene.lights[1].type");
  expect_refused(scene_of({band, json{{"type", 7}}}), "scene.lights[1].type");
  expect_refused(scene_of({json{{"type", "directional"}}}), "scene.lights[0].elevation");
  expect_refused(scene_of({directional("high")}), "scene.lights[0].elevation");
  expect_refused(scene_of({band, directional(30, "east")}), "scene.lights[1].azimuth");
  expect_refused(scene_of({directional(30, 0, "heavy")}), "scene.lights[0].weight");
  expect_refused(scene_of({json{{"type", "directional"}, {"elevation", 30}, {"sun_radius", -1}}}),
                 "scene.lights[0].sun_radius");
  expect_refused(scene_of({band}, {{"epsilon", -0.1}}), "scene.epsilon");
  expect_refused(scene_of({band}, {{"epsilon", "small"}}), "scene.epsilon");
  expect_refused(scene_of({band}, {{"interreflection", 1}}), "scene.interreflection");
  expect_refused(scene_of({band}, {{"interreflection", {{"bounces", 0}, {"albedo", 1.5}}}}),
                 "scene.interreflection.albedo");
  expect_refused(scene_of({band}, {{"interreflection", {{"bounces", 0}, {"albedo", -0.5}}}}),
                 "scene.interreflection.albedo");
  expect_refused(scene_of({band}, {{"interreflection", {{"bounces", -1}}}}),
                 "scene.interreflection.bounces");
  expect_refused(scene_of({band}, {{"interreflection", {{"bounces", 0.5}}}}),
                 "scene.interreflection.bounces");
  // The error message starts with the field too, so a user sees where.
  try {
    const BakeSpec s = parse_spec(json{{"scene", scene_of({band}, {{"epsilon", -1}})}});
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("scene.epsilon"), std::string::npos) << e.what();
  }
  // Valid interreflection settings (no bounce) are accepted.
  expect_accepted(scene_of({band}, {{"interreflection", {{"bounces", 0}, {"albedo", 0.3}}}}));
}

TEST(SceneSpec, ElevationIsADegreeOrAnOrderedIntervalInZeroToNinety) {
  for (json e : {json(0), json(45.5), json(90), json::array({0, 90}), json::array({25, 70}),
                 json::array({30, 30})})
    expect_accepted(scene_of({directional(e, {0, 90})}));
  for (json e : {json(-1), json(90.5), json(400), json::array({-5, 30}), json::array({30, 95}),
                 json::array({60, 30}), json::array({10}), json::array({10, 20, 30}), json::array(),
                 json::array({"a", 20}), json(true)})
    expect_refused(scene_of({directional(e, {0, 90})}), "scene.lights[0].elevation");
  // The second light's field, not the first's.
  expect_refused(scene_of({directional({0, 10}), directional({50, 40})}),
                 "scene.lights[1].elevation");
}

TEST(SceneSpec, AzimuthIsADegreeOrAnIntervalThatMayWrap) {
  for (json a : {json(0), json(-360), json(360), json::array({0, 360}), json::array({-180, 180}),
                 json::array({300, 60}), json::array({-60, 60}), json::array({90, 270})})
    expect_accepted(scene_of({directional({10, 20}, a)}));
  for (json a : {json(361), json(-360.5), json::array({0, 400}), json::array({-400, 0}),
                 json::array({10}), json::array({1, 2, 3}), json::array({"n", 20})})
    expect_refused(scene_of({directional({10, 20}, a)}), "scene.lights[0].azimuth");

  auto light = [](const json& l) { return parse_scene(scene_of({l}), "scene").lights.at(0); };
  // [300, 60] goes counter-clockwise from 300 through 360 = 0 to 60: 120 degrees.
  for (const json& a : {json::array({300, 60}), json::array({-60, 60})}) {
    const DirectionalLight d = light(directional({10, 20}, a));
    EXPECT_FALSE(d.full_azimuth);
    EXPECT_NEAR(d.azimuth_span(), 120 * kRad, 1e-12) << a.dump();
    for (double deg : {300.0, 330.0, 359.9, 0.0, 10.0, 60.0})
      EXPECT_TRUE(d.contains_azimuth(deg * kRad)) << a.dump() << " " << deg;
    for (double deg : {61.0, 90.0, 180.0, 299.0})
      EXPECT_FALSE(d.contains_azimuth(deg * kRad)) << a.dump() << " " << deg;
  }
  // [90, 270] does not wrap: the -x half.
  const DirectionalLight west = light(directional({10, 20}, {90, 270}));
  EXPECT_NEAR(west.azimuth_span(), kPi, 1e-12);
  EXPECT_TRUE(west.contains_azimuth(kPi));
  EXPECT_FALSE(west.contains_azimuth(0.0));
  // A whole turn, or no azimuth at all: every azimuth.
  for (const json& l : {directional({10, 20}, {0, 360}), directional({10, 20}, {-180, 180}),
                        directional({10, 20})}) {
    const DirectionalLight d = light(l);
    EXPECT_TRUE(d.full_azimuth) << l.dump();
    EXPECT_NEAR(d.azimuth_span(), 2 * kPi, 1e-12);
    for (double deg : {0.0, 123.0, 359.0}) EXPECT_TRUE(d.contains_azimuth(deg * kRad));
  }
  // One elevation and one azimuth: a fixed light. A range collapsed in one angle only is not.
  EXPECT_TRUE(light(directional(45, 10)).fixed());
  EXPECT_TRUE(light(directional({45, 45}, {-30, -30})).fixed());
  EXPECT_FALSE(light(directional(45, {0, 10})).fixed());
  EXPECT_FALSE(light(directional({40, 50}, 10)).fixed());
  EXPECT_FALSE(light(directional(45)).fixed());  // a ring at 45 degrees, every azimuth
}

TEST(SceneSpec, WeightsMustBePositive) {
  for (json w : {json(0), json(-1), json(-1e-9)}) {
    expect_refused(scene_of({directional({10, 20}, {0, 90}, w)}), "scene.lights[0].weight");
    expect_refused(scene_of({directional({10, 20}), json{{"type", "sky"}, {"weight", w}}}),
                   "scene.lights[1].weight");
  }
  expect_refused(scene_of({json{{"type", "sky"}, {"weight", "bright"}}}), "scene.lights[0].weight");
  for (json w : {json(1e-3), json(1), json(2.5)}) {
    expect_accepted(scene_of({directional({10, 20}, {0, 90}, w)}));
    expect_accepted(scene_of({json{{"type", "sky"}, {"weight", w}}}));
  }
  const Scene s = parse_scene(
      scene_of({directional({10, 20}, {0, 90}, 2.5), json{{"type", "sky"}, {"weight", 0.25}}}),
      "scene");
  EXPECT_DOUBLE_EQ(s.lights.at(0).weight, 2.5);
  ASSERT_TRUE(s.sky.has_value());
  EXPECT_DOUBLE_EQ(*s.sky, 0.25);
  // Defaults: weight 1, epsilon 0.01 (METHOD 9's small weight outside the domain).
  const Scene d = parse_scene(scene_of({directional({10, 20})}), "scene");
  EXPECT_DOUBLE_EQ(d.lights.at(0).weight, 1.0);
  EXPECT_DOUBLE_EQ(d.epsilon, 0.01);
  EXPECT_FALSE(d.sky.has_value());
}

TEST(SceneSpec, AtMostOneSky) {
  const json sky = {{"type", "sky"}};
  expect_accepted(scene_of({sky}));
  expect_accepted(scene_of({directional({10, 20}), sky}));
  expect_refused(scene_of({sky, sky}), "scene.lights");
  expect_refused(scene_of({sky, directional({10, 20}), json{{"type", "sky"}, {"weight", 0.5}}}),
                 "scene.lights");
}

TEST(SceneSpec, AtMostFourDirectionalRanges) {
  std::vector<json> four;
  for (int i = 0; i < 4; ++i) four.push_back(directional({10.0 * i, 10.0 * i + 5}, {0, 90}));
  expect_accepted(scene_of(four));
  std::vector<json> five = four;
  five.push_back(directional({60, 70}));
  expect_refused(scene_of(five), "scene.lights");
  // Fixed lights are not ranges: four ranges and some fixed lights are fine.
  std::vector<json> mixed = four;
  for (int i = 0; i < 3; ++i) mixed.push_back(directional(30 + i, 45 * i));
  expect_accepted(scene_of(mixed));
}

TEST(SceneSpec, UnknownKeysAreRefused) {
  const json band = directional({25, 70}, {90, 270});
  expect_refused(scene_of({band}, {{"exposure", 1}}), "scene.exposure");
  json l = band;
  l["color"] = "white";
  expect_refused(scene_of({l}), "scene.lights[0].color");
  expect_refused(scene_of({band, json{{"type", "sky"}, {"color", "blue"}}}),
                 "scene.lights[1].color");
  expect_refused(scene_of({band}, {{"interreflection", {{"bounces", 0}, {"roughness", 1}}}}),
                 "scene.interreflection.roughness");
  // The empty key still gets a field the user can be shown.
  json e = band;
  e[""] = 1;
  expect_refused(scene_of({e}), "scene.lights[0]");
}

TEST(SceneSpec, OmittedOutputsFollowTheScene) {
  const json band = directional({25, 70}, {90, 270});
  const json sky = {{"type", "sky"}};
  {
    const BakeSpec s = parse_spec(json{{"scene", scene_of({band})}});
    EXPECT_EQ(s.outputs, std::vector<MapKind>{MapKind::shadowed_normal});
    EXPECT_TRUE(s.uses_scene_projection());
  }
  {
    const BakeSpec s = parse_spec(json{{"scene", scene_of({sky})}});
    EXPECT_EQ(s.outputs, std::vector<MapKind>{MapKind::ao});
    EXPECT_FALSE(s.uses_scene_projection());  // no range: nothing to fit but the seed's
  }
  {
    const BakeSpec s = parse_spec(json{{"scene", scene_of({band, sky})}});
    EXPECT_EQ(s.outputs.size(), 2u);
    EXPECT_TRUE(s.wants(MapKind::shadowed_normal));
    EXPECT_TRUE(s.wants(MapKind::ao));
  }
  // No scene: the defaults, as before scenes existed.
  const BakeSpec defaults;
  EXPECT_EQ(parse_spec(json::object()).outputs, defaults.outputs);
}

TEST(SceneSpec, ExplicitOutputsAreKept) {
  const json band = directional({25, 70}, {90, 270});
  const json sky = {{"type", "sky"}};
  for (const json& scene : {scene_of({band}), scene_of({sky}), scene_of({band, sky})}) {
    const BakeSpec s = parse_spec(json{{"outputs", {"normal", "bent_normal"}}, {"scene", scene}});
    EXPECT_EQ(s.outputs, (std::vector<MapKind>{MapKind::normal, MapKind::bent_normal}))
        << scene.dump();
    EXPECT_FALSE(s.uses_scene_projection());  // no shadowed_normal wanted
  }
  const BakeSpec s =
      parse_spec(json{{"outputs", {"ao", "shadowed_normal"}}, {"scene", scene_of({band})}});
  EXPECT_EQ(s.outputs, (std::vector<MapKind>{MapKind::ao, MapKind::shadowed_normal}));
  EXPECT_TRUE(s.uses_scene_projection());
}

TEST(SceneSpec, NormalisedJsonRoundTripsWithAScene) {
  const json in = {
      {"depth", 0.2},
      {"borders", "clamp"},
      {"scene",
       scene_of({directional({10, 60}, {300, 60}, 2), directional({30, 90}, nullptr, 0.5),
                 directional(45, -30), json{{"type", "sky"}, {"weight", 0.1}}},
                {{"epsilon", 0.02}, {"interreflection", {{"bounces", 0}, {"albedo", 0.3}}}})}};
  const BakeSpec a = parse_spec(in);
  const BakeSpec b = parse_spec(a.to_json());
  EXPECT_EQ(a.to_json(), b.to_json());
  ASSERT_TRUE(a.to_json().contains("scene"));
  ASSERT_TRUE(b.scene.has_value());
  const Scene& s = *b.scene;
  ASSERT_EQ(s.lights.size(), 3u);
  EXPECT_DOUBLE_EQ(s.epsilon, 0.02);
  ASSERT_TRUE(s.sky.has_value());
  EXPECT_DOUBLE_EQ(*s.sky, 0.1);
  ASSERT_TRUE(s.interreflection.has_value());
  EXPECT_DOUBLE_EQ(s.interreflection->albedo, 0.3);
  EXPECT_EQ(s.interreflection->bounces, 0);
  // The wrapped range survives as a wrapped range; the ring stays full; the fixed light fixed.
  EXPECT_NEAR(s.lights[0].elevation0, 10 * kRad, 1e-12);
  EXPECT_NEAR(s.lights[0].elevation1, 60 * kRad, 1e-12);
  EXPECT_NEAR(s.lights[0].azimuth_span(), 120 * kRad, 1e-9);
  EXPECT_TRUE(s.lights[0].contains_azimuth(0.0));
  EXPECT_FALSE(s.lights[0].contains_azimuth(kPi));
  EXPECT_DOUBLE_EQ(s.lights[0].weight, 2.0);
  EXPECT_TRUE(s.lights[1].full_azimuth);
  EXPECT_DOUBLE_EQ(s.lights[1].weight, 0.5);
  EXPECT_TRUE(s.lights[2].fixed());
  EXPECT_NEAR(s.lights[2].elevation0, 45 * kRad, 1e-12);
  EXPECT_TRUE(s.lights[2].contains_azimuth(330 * kRad));
  // Outputs were implied by the scene: they stay what they were.
  EXPECT_EQ(a.outputs, b.outputs);
  // The same projection after the trip.
  const SceneProjection pa = scene_projection(*a.scene, 64), pb = scene_projection(s, 64);
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(pa.m[i], pb.m[i], 1e-9);
}

TEST(SceneSpec, NoSceneMeansNoSceneKey) {
  for (const json& in : {json::object(), json{{"scene", nullptr}}, json{{"quality", "draft"}}}) {
    const BakeSpec s = parse_spec(in);
    EXPECT_FALSE(s.scene.has_value()) << in.dump();
    EXPECT_FALSE(s.to_json().contains("scene")) << in.dump();
    EXPECT_FALSE(s.uses_scene_projection());
  }
  const BakeSpec in_code;
  EXPECT_FALSE(in_code.to_json().contains("scene"));
}

TEST(SceneSpec, DegenerateDomainIsRefusedNamingTheScene) {
  // Ranges without extent (a line in elevation or in azimuth) and no weight anywhere else: M = 0.
  const json lines[] = {directional({30, 30}, {0, 90}), directional({0, 90}, {45, 45}),
                        directional(30)};
  for (const json& l : lines) {
    EXPECT_EQ(error_field(json{{"scene", scene_of({l}, {{"epsilon", 0}})}}), "scene") << l.dump();
    EXPECT_EQ(error_field(
                  json{{"scene", scene_of({l, directional({0, 90}, {10, 10})}, {{"epsilon", 0}})}}),
              "scene")
        << l.dump();
    // Any weight outside the domain makes M = base (2 pi / 3) I + ... invertible again.
    expect_accepted(scene_of({l}, {{"epsilon", 0.01}}));
    expect_accepted(scene_of({l, json{{"type", "sky"}, {"weight", 0.2}}}, {{"epsilon", 0}}));
  }
  // epsilon 0 with a range of real extent is a valid fit.
  expect_accepted(scene_of({directional({25, 70}, {90, 270})}, {{"epsilon", 0}}));
  // Not a fit at all when shadowed_normal is not wanted: nothing to refuse.
  const BakeSpec ao = parse_spec(
      json{{"outputs", json::array({"ao"})}, {"scene", scene_of({lines[0]}, {{"epsilon", 0}})}});
  EXPECT_FALSE(ao.uses_scene_projection());
}

// --- scene_projection: M, A, C and the bands ----------------------------------------------------

Scene scene_from(const json& j) {
  return parse_scene(j, "scene");
}

void expect_matrix_near(const Mat3& a, const Mat3& b, double tol, const std::string& what) {
  for (int i = 0; i < 9; ++i)
    EXPECT_NEAR(a[i], b[i], tol) << what << " element " << i << " (" << a[i] << " vs " << b[i]
                                 << ")";
}

Mat3 times(const Mat3& a, const Mat3& b) {
  Mat3 c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) c[3 * i + j] += a[3 * i + k] * b[3 * k + j];
  return c;
}

Mat3 identity(double s) {
  return {s, 0, 0, 0, s, 0, 0, 0, s};
}

// Scenes of every shape: one box, a wrapped box, a ring, overlapping weights, a sky above
// epsilon, lines and fixed lights mixed in, epsilon 0.
std::vector<json> sample_scenes() {
  return {
      scene_of({directional({25, 70}, {90, 270})}),
      scene_of({directional({40, 50}, {0, 30})}),
      scene_of({directional({10, 60}, {300, 60}, 2)}),
      scene_of({directional({20, 40})}, {{"epsilon", 0.1}}),
      scene_of({directional({10, 60}, {300, 60}, 2), directional({30, 90}, nullptr, 0.5),
                json{{"type", "sky"}, {"weight", 0.1}}},
               {{"epsilon", 0.02}}),
      scene_of({directional({0, 30}, {45, 135}), directional({20, 45}, {90, 180}, 3)},
               {{"epsilon", 0}}),
      scene_of({directional({5, 85}, {-100, 17.5}, 0.7), directional({15, 35}, {10, 200}, 1.5),
                directional(30, 75), directional({50, 50}, {0, 90})},
               {{"epsilon", 0.05}}),
      scene_of({directional({0, 90}, {0, 360}, 0.25), directional({60, 80}, {200, 220}, 4),
                json{{"type", "sky"}, {"weight", 0.4}}}),
  };
}

// METHOD 9: over the whole hemisphere M = int L L^T dL = (2 pi / 3) I. A range covering it with
// weight W > base gives w = W everywhere: M = (2 pi / 3) W I, A = base (2 pi / 3) M^-1 =
// (base / W) I, C = (2 pi / D) M^-1 = 3 / (D W) I, and every slice one band [0, pi/2] of weight
// W - base.
TEST(SceneProjection, WholeHemisphereRangeIsTheSeedsMatrix) {
  struct Case {
    double weight, epsilon;
    json sky;
  };
  for (const Case& k : {Case{1, 0.01, nullptr}, Case{1, 0.3, nullptr}, Case{2, 0.01, nullptr},
                        Case{1, 0.01, 0.25}, Case{5, 0, nullptr}}) {
    std::vector<json> lights = {directional({0, 90}, {0, 360}, k.weight)};
    if (!k.sky.is_null()) lights.push_back(json{{"type", "sky"}, {"weight", k.sky}});
    const Scene scene = scene_from(scene_of(lights, {{"epsilon", k.epsilon}}));
    const double base = k.sky.is_null() ? k.epsilon : std::max(k.epsilon, k.sky.get<double>());
    for (int d : {8, 64, 1024}) {
      SCOPED_TRACE("weight " + std::to_string(k.weight) + " epsilon " + std::to_string(k.epsilon) +
                   " D " + std::to_string(d));
      const SceneProjection p = scene_projection(scene, d);
      expect_matrix_near(p.m, identity(2 * kPi / 3 * k.weight), 1e-12, "M");
      expect_matrix_near(p.a, identity(base / k.weight), 1e-12, "A");
      expect_matrix_near(p.c, identity(3.0 / (d * k.weight)), 1e-12, "C");
      ASSERT_EQ(p.bands.size(), static_cast<std::size_t>(d));
      for (const auto& bands : p.bands) {
        ASSERT_EQ(bands.size(), 1u);
        EXPECT_NEAR(bands[0].elevation0, 0.0, 1e-12);
        EXPECT_NEAR(bands[0].elevation1, kPi / 2, 1e-12);
        EXPECT_NEAR(bands[0].weight, k.weight - base, 1e-12);
      }
    }
  }
}

// A ring [e0, e1] at every azimuth, weight W: the azimuth integrals kill the off-diagonal terms
// (int cos phi = int sin phi = int cos phi sin phi = 0 over a turn; int cos^2 = int sin^2 = pi), so
//   M = base (2 pi / 3) I + (W - base) diag(pi K, pi K, 2 pi Z),
//   K = int cos^3 = [s - s^3/3], Z = int sin^2 cos = [s^3 / 3] between s0 = sin e0, s1 = sin e1.
TEST(SceneProjection, RingHasClosedFormMoments) {
  for (auto [e0, e1, w, eps] : {std::tuple{0.0, 30.0, 1.0, 0.01}, std::tuple{20.0, 40.0, 2.0, 0.1},
                                std::tuple{60.0, 90.0, 1.0, 0.0}}) {
    const Scene scene =
        scene_from(scene_of({directional({e0, e1}, nullptr, w)}, {{"epsilon", eps}}));
    const double s0 = std::sin(e0 * kRad), s1 = std::sin(e1 * kRad);
    const double k = (s1 - s1 * s1 * s1 / 3) - (s0 - s0 * s0 * s0 / 3);
    const double z = (s1 * s1 * s1 - s0 * s0 * s0) / 3;
    const double b = eps * 2 * kPi / 3;
    const Mat3 expected = {b + (w - eps) * kPi * k,    0, 0, 0, b + (w - eps) * kPi * k, 0, 0, 0,
                           b + (w - eps) * 2 * kPi * z};
    expect_matrix_near(scene_projection(scene, 32).m, expected, 1e-12,
                       "ring " + std::to_string(e0) + ".." + std::to_string(e1));
  }
  // The -x half [90, 270] of the band [0, 90]: int cos phi dphi = -2, so M_xz = -2 int sin cos^2
  // = -2/3, M_xx = (pi/2) int cos^3 = pi/3, M_zz = pi int sin^2 cos = pi/3, M_yy = pi/3, the
  // rest 0 (epsilon 0: the box alone).
  const Scene half = scene_from(scene_of({directional({0, 90}, {90, 270})}, {{"epsilon", 0}}));
  const Mat3 expected = {kPi / 3, 0, -2.0 / 3, 0, kPi / 3, 0, -2.0 / 3, 0, kPi / 3};
  expect_matrix_near(scene_projection(half, 32).m, expected, 1e-12, "half hemisphere");
}

// M against an independent quadrature of int w L L^T dL (Gauss-Legendre on every cell of the
// scene's own weight function, scene_oracle.hpp); and the properties a least-squares system has:
// symmetric positive definite, M A = base (2 pi / 3) I, M C = (2 pi / D) I.
TEST(SceneProjection, MatchesQuadratureAndIsSymmetricPositiveDefinite) {
  for (const json& j : sample_scenes()) {
    SCOPED_TRACE(j.dump());
    const Scene scene = scene_from(j);
    const test::OracleScene oracle = test::oracle_scene(j);
    EXPECT_DOUBLE_EQ(scene.base_weight(), oracle.base());
    for (int d : {7, 64}) {
      const SceneProjection p = scene_projection(scene, d);
      expect_matrix_near(p.m, test::oracle_m(oracle), 1e-12, "M vs quadrature");
      for (int i = 0; i < 3; ++i)
        for (int k = 0; k < 3; ++k) EXPECT_EQ(p.m[3 * i + k], p.m[3 * k + i]) << "symmetric";
      Vec3 x{};
      EXPECT_TRUE(test::solve_spd(p.m, {1, 2, 3}, x)) << "positive definite (Cholesky)";
      const double b = oracle.base() * 2 * kPi / 3;
      expect_matrix_near(times(p.m, p.a), identity(b), 1e-12, "M A");
      expect_matrix_near(times(p.m, p.c), identity(2 * kPi / d), 1e-12, "M C");
    }
  }
}

// The bands are how the slice integration weighs each elevation in slice k: integrated over the
// slice's azimuths they must give the scene's extra weight (w - base) over exactly that slice,
//   sum_bands weight (sin e1 - sin e0) (2 pi / D) = int_slice int (w - base) cos(theta) dtheta
//   dphi,
// for any D, aligned with the ranges' edges or not; summed over k, the boxes' weighted areas.
TEST(SceneProjection, BandWeightsIntegrateToTheBoxAreas) {
  for (const json& j : sample_scenes()) {
    SCOPED_TRACE(j.dump());
    const Scene scene = scene_from(j);
    const test::OracleScene oracle = test::oracle_scene(j);
    for (int d : {4, 7, 24, 64, 1000}) {
      const SceneProjection p = scene_projection(scene, d);
      ASSERT_EQ(p.bands.size(), static_cast<std::size_t>(d));
      double total = 0;
      for (int k = 0; k < d; ++k) {
        double area = 0, top = 0;
        ASSERT_LE(p.bands[k].size(), static_cast<std::size_t>(max_scene_bands())) << "slice " << k;
        for (const SceneBand& b : p.bands[k]) {
          EXPECT_GT(b.weight, 0.0);
          EXPECT_GE(b.elevation0, top) << "ascending, disjoint";
          EXPECT_LT(b.elevation0, b.elevation1);
          EXPECT_LE(b.elevation1, kPi / 2 + 1e-15);
          top = b.elevation1;
          area += b.weight * (std::sin(b.elevation1) - std::sin(b.elevation0)) * 2 * kPi / d;
        }
        const double expected =
            test::oracle_extra_solid_angle(oracle, 360.0 * k / d, 360.0 * (k + 1) / d);
        EXPECT_NEAR(area, expected, 1e-12) << "D " << d << " slice " << k;
        total += area;
      }
      EXPECT_NEAR(total, test::oracle_extra_solid_angle(oracle, 0, 360), 1e-11) << "D " << d;
    }
  }
}

// Worked by hand: the box [30, 60] x [10, 100] degrees, weight 1, epsilon 0.01, D = 4 (slices of
// 90 degrees): slice 0 = [0, 90] holds 80 of its 90 degrees, slice 1 = [90, 180] 10.
TEST(SceneProjection, BandsOfOneBoxAreItsShareOfEachSlice) {
  const Scene scene = scene_from(scene_of({directional({30, 60}, {10, 100})}));
  const SceneProjection p = scene_projection(scene, 4);
  ASSERT_EQ(p.bands.size(), 4u);
  ASSERT_EQ(p.bands[0].size(), 1u);
  ASSERT_EQ(p.bands[1].size(), 1u);
  EXPECT_TRUE(p.bands[2].empty());
  EXPECT_TRUE(p.bands[3].empty());
  for (int k : {0, 1}) {
    EXPECT_NEAR(p.bands[k][0].elevation0, 30 * kRad, 1e-12);
    EXPECT_NEAR(p.bands[k][0].elevation1, 60 * kRad, 1e-12);
  }
  EXPECT_NEAR(p.bands[0][0].weight, 0.99 * 80 / 90, 1e-12);
  EXPECT_NEAR(p.bands[1][0].weight, 0.99 * 10 / 90, 1e-12);
}

// [300, 60] covers 300..360..60: the same weight function as the union of [300, 360] and
// [0, 60], and as [-60, 60], so the same M, A, C and bands for any D.
TEST(SceneProjection, WrappedAzimuthIsTheUnionOfItsTwoParts) {
  const json wrapped = scene_of({directional({10, 60}, {300, 60}, 2)});
  const json negative = scene_of({directional({10, 60}, {-60, 60}, 2)});
  const json parts =
      scene_of({directional({10, 60}, {300, 360}, 2), directional({10, 60}, {0, 60}, 2)});
  for (int d : {7, 24, 1024}) {
    const SceneProjection a = scene_projection(scene_from(wrapped), d);
    for (const json& other : {negative, parts}) {
      SCOPED_TRACE(other.dump() + " D " + std::to_string(d));
      const SceneProjection b = scene_projection(scene_from(other), d);
      expect_matrix_near(a.m, b.m, 1e-12, "M");
      expect_matrix_near(a.a, b.a, 1e-12, "A");
      expect_matrix_near(a.c, b.c, 1e-12, "C");
      // The same weight at every elevation of every slice.
      auto weight_at = [](const std::vector<SceneBand>& bands, double theta) {
        double w = 0;
        for (const auto& band : bands)
          if (band.elevation0 < theta && theta < band.elevation1) w += band.weight;
        return w;
      };
      for (int k = 0; k < d; ++k)
        for (double deg = 0.5; deg < 90; deg += 1)
          ASSERT_NEAR(weight_at(a.bands[k], deg * kRad), weight_at(b.bands[k], deg * kRad), 1e-12)
              << "slice " << k << " elevation " << deg;
    }
    // And M is the quadrature of the box from 300 to 420 degrees.
    test::OracleScene box;
    box.ranges.push_back({10, 60, false, 300, 120, 2});
    expect_matrix_near(a.m, test::oracle_m(box), 1e-12, "M of [300, 420]");
  }
}

// --- the projection with exact horizons vs the brute-force fit ----------------------------------

// c by bake/scene.hpp's formula c = N - A (N - c_seed) - C O, O = sum_k sum_bands weight
// int (omega.N) omega cos(theta) dtheta over each band cut to the occluded [theta_N, theta_h],
// with the reference's exact horizons and c_seed at D azimuths.
Vec3 projected_c(const reference::PreparedMap& map, int col, int row, const Scene& scene) {
  const int d = map.options().directions;
  const SceneProjection p = scene_projection(scene, d);
  const reference::TexelMaps t = reference::bake_texel(map, col, row);
  const std::vector<double> slopes = reference::horizon_slopes(map, col, row);
  const Vec3& n = t.normal;
  Vec3 o{};
  for (int k = 0; k < d; ++k) {
    const double phi = 2 * kPi * (k + 0.5) / d;
    const double theta_n = std::atan2(-(n[0] * std::cos(phi) + n[1] * std::sin(phi)), n[2]);
    const double theta_h = std::atan(slopes[k]);  // -inf (no sample) gives -pi/2
    const double top = std::max(theta_n, theta_h);
    for (const SceneBand& b : p.bands[k])
      test::gauss12().over(std::max(b.elevation0, theta_n), std::min(b.elevation1, top),
                           [&](double theta, double wt) {
                             const Vec3 l = test::direction(theta, phi);
                             const double f = b.weight * wt * std::cos(theta) * test::dot(l, n);
                             for (int i = 0; i < 3; ++i) o[i] += f * l[i];
                           });
  }
  Vec3 c{};
  for (int i = 0; i < 3; ++i) {
    c[i] = n[i];
    for (int j = 0; j < 3; ++j)
      c[i] -= p.a[3 * i + j] * (n[j] - t.shadowed_normal[j]) + p.c[3 * i + j] * o[j];
  }
  return c;
}

// Texels of a small map to check: the four corners and two edge texels (the clamp border's
// cases), and interior ones spread over the map.
std::vector<std::pair<int, int>> sample_texels(int w, int h, int interior) {
  std::vector<std::pair<int, int>> t = {{0, 0},         {w - 1, 0}, {0, h - 1},
                                        {w - 1, h - 1}, {w / 2, 0}, {0, h / 2}};
  for (int i = 0; i < interior; ++i) t.push_back({(7 * i + 3) % w, (5 * i + 2) % h});
  return t;
}

// The brute-force fit (scene_oracle.hpp) at every texel of `texels`, on all hardware threads.
std::vector<test::BruteFit> brute_fits(const HeightField& f, const reference::Options& opt,
                                       const std::vector<std::pair<int, int>>& texels,
                                       const test::OracleScene& scene, int azimuths) {
  std::vector<test::BruteFit> fits(texels.size());
  const unsigned n = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < n; ++t)
    pool.emplace_back([&, t] {
      for (std::size_t i = t; i < texels.size(); i += n)
        fits[i] = test::brute_force_fit(f, opt, texels[i].first, texels[i].second, scene, azimuths);
    });
  for (auto& th : pool) th.join();
  return fits;
}

// The oracle's own checks: it holds c = N exactly (to quadrature rounding) where nothing
// occludes, and its c_seed (ray-cast visibility, no horizon walk) is the reference's METHOD 1
// shadowed normal. The reference at D = 1024 is within ~1e-5 of the D -> infinity limit here;
// the oracle's midpoint rule over 360 azimuths on horizons with kinks is within ~1e-4 (measured:
// 360 vs 1440 azimuths differ by <= 7e-5 on these maps); bisection to 2^-26 rad and
// Gauss-Legendre add < 1e-7. Tolerance 3e-4.
TEST(SceneOracle, ExactWhereUnoccludedAndItsSeedIsTheReference) {
  const json j = scene_of({directional({25, 70}, {90, 270})});
  const test::OracleScene scene = test::oracle_scene(j);
  reference::Options opt;
  opt.borders = Borders::clamp;
  opt.depth = 1.0 / 16;
  // H = 0.25 x + 0.125 y in texel units: a plane, held exactly in float (reference_test.cpp).
  const HeightField plane = test::make_field(
      16, 9, [](int c, int r) { return static_cast<float>(0.25 * c + 0.125 * (8 - r) + 0.5); });
  for (const auto& [col, row] : sample_texels(16, 9, 2)) {
    const test::BruteFit fit = test::brute_force_fit(plane, opt, col, row, scene, 360);
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(fit.seed[a], fit.normal[a], 1e-12) << col << "," << row;
      EXPECT_NEAR(fit.c[a], fit.normal[a], 1e-12) << col << "," << row;
    }
  }
  for (Borders b : {Borders::clamp, Borders::wrap}) {
    const HeightField f = test::noise(24, 20, 3);
    opt.borders = b;
    opt.depth = 0.08;
    opt.directions = 1024;
    const reference::PreparedMap map(f, opt);
    const auto texels = sample_texels(24, 20, 4);
    const auto fits = brute_fits(f, opt, texels, scene, 360);
    for (std::size_t i = 0; i < texels.size(); ++i) {
      const auto [col, row] = texels[i];
      const reference::TexelMaps ref = reference::bake_texel(map, col, row);
      EXPECT_EQ(fits[i].monotonicity_violations, 0);
      for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(fits[i].normal[a], ref.normal[a], 1e-15);
        EXPECT_NEAR(fits[i].seed[a], ref.shadowed_normal[a], 3e-4) << col << "," << row;
      }
    }
  }
}

// scene_projection with exact horizons (the slice form the kernels are to compute) is the
// least-squares fit of METHOD 9: against the brute force, within the same budget as above (the
// reference at D = 1024, the oracle at 360 azimuths; measured max 7e-5 on these scenes, which
// include a narrow domain and epsilon 0, where M^-1 amplifies most). Tolerance 3e-4.
TEST(SceneProjection, WithExactHorizonsIsTheBruteForceFit) {
  const json scenes[] = {
      scene_of({directional({25, 70}, {90, 270})}),
      scene_of({directional({40, 50}, {0, 30})}),
      scene_of({directional({10, 60}, {300, 60}, 2), directional({30, 90}, nullptr, 0.5),
                json{{"type", "sky"}, {"weight", 0.1}}},
               {{"epsilon", 0.02}}),
      scene_of({directional({0, 30}, {45, 135}), directional({20, 45}, {90, 180}, 3)},
               {{"epsilon", 0}}),
  };
  for (Borders b : {Borders::clamp, Borders::wrap}) {
    const HeightField f = test::noise(20, 16, 21);
    reference::Options opt;
    opt.borders = b;
    opt.depth = 0.08;
    opt.directions = 1024;
    const reference::PreparedMap map(f, opt);
    const auto texels = sample_texels(20, 16, 2);
    for (const json& j : scenes) {
      SCOPED_TRACE(j.dump() + (b == Borders::wrap ? " wrap" : " clamp"));
      const auto fits = brute_fits(f, opt, texels, test::oracle_scene(j), 360);
      double worst = 0, moved = 0;
      for (std::size_t i = 0; i < texels.size(); ++i) {
        const Vec3 c = projected_c(map, texels[i].first, texels[i].second, scene_from(j));
        for (int a = 0; a < 3; ++a) {
          worst = std::max(worst, std::abs(c[a] - fits[i].c[a]));
          moved = std::max(moved, std::abs(fits[i].c[a] - fits[i].seed[a]));
        }
      }
      EXPECT_LT(worst, 3e-4);
      // The check has teeth: the scene moves c far more than the tolerance.
      EXPECT_GT(moved, 0.05);
      std::printf("projection vs brute force: max |dc| %.2e (scene moves c by up to %.3f)\n", worst,
                  moved);
    }
  }
}

}  // namespace
}  // namespace hbake
