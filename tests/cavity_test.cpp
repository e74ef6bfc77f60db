// The cavity map (maps.cpp "cavity", docs/method.md "Cavity"): max(0, mean_window(H) - H) / r,
// H in texel units. Checked against closed forms (a bowl z = k (x^2 + y^2) gives 2 k (r + 1) / 3
// at every texel whose window lies in the map; domes, planes and flats give 0), against the
// double-precision CPU reference (the exact path) for both border rules, across a wrapped seam,
// and through the files and the spec like every map.
#include <gtest/gtest.h>

#include <cmath>

#include "bake/engine.hpp"
#include "bake/map_file.hpp"
#include "common/error.hpp"
#include "io/map_writer.hpp"
#include "surface_map_checks.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

using nlohmann::json;

// Heights given directly in texel units: depth = 1 / width makes H = h.
BakeSpec cavity_spec(int width, Borders b, int radius) {
  BakeSpec s = parse_spec(json{{"outputs", {"cavity"}}, {"cavity", {{"radius", radius}}}});
  s.depth = 1.0 / width;
  s.borders = b;
  return s;
}

MapImage bake_cavity(const HeightField& f, const BakeSpec& s) {
  return test::bake_one_map(f, s);
}

float at(const MapImage& m, int c, int r) {
  return m.pixels[static_cast<std::size_t>(r) * m.width + c];
}

// The window's mean of k (x^2 + y^2) about the texel is k (x0^2 + y0^2) + 2 k r (r + 1) / 3
// (the odd terms cancel): the cavity is 2 k (r + 1) / 3 wherever the window lies in the map, on
// the device and in the reference.
TEST(Cavity, BowlGivesTwoThirdsKTimesRPlusOne) {
  const int n = 40;
  const double k = 0.01, cx = 17.0, cy = 22.5;
  const HeightField bowl = test::make_field(n, n, [&](int c, int r) {
    return static_cast<float>(k * ((c - cx) * (c - cx) + (r - cy) * (r - cy)));
  });
  for (Algorithm a : {Algorithm::sweep, Algorithm::exact})
    for (int radius : {1, 4}) {
      BakeSpec s = cavity_spec(n, Borders::clamp, radius);
      s.horizon.algorithm = a;
      const MapImage m = bake_cavity(bowl, s);
      const double want = 2.0 * k * (radius + 1) / 3.0;
      for (int r = radius; r < n - radius; ++r)
        for (int c = radius; c < n - radius; ++c)
          ASSERT_NEAR(at(m, c, r), want, 2e-4 * want)
              << "radius " << radius << " texel " << c << "," << r << " exact "
              << (a == Algorithm::exact);
    }
}

TEST(Cavity, DomesPlanesAndFlatsAreZero) {
  const int n = 32;
  const HeightField dome = test::make_field(n, n, [&](int c, int r) {
    return static_cast<float>(10.0 - 0.02 * ((c - 15.5) * (c - 15.5) + (r - 15.5) * (r - 15.5)));
  });
  const HeightField plane = test::plane(n, n, 0.5f, 0.01f, -0.02f);
  for (const HeightField* f : {&dome, &plane}) {
    const MapImage m = bake_cavity(*f, cavity_spec(n, Borders::clamp, 3));
    for (int r = 3; r < n - 3; ++r)
      for (int c = 3; c < n - 3; ++c) ASSERT_NEAR(at(m, c, r), 0.0f, 1e-6f) << c << "," << r;
  }
  const MapImage flat =
      bake_cavity(test::plane(n, n, 0.3f, 0.0f, 0.0f), cavity_spec(n, Borders::wrap, 2));
  for (float v : flat.pixels) ASSERT_EQ(v, 0.0f);
}

// The device kernel (float) against the CPU reference (double) on noise, every texel, both
// border rules (the clamp border repeats the edge texel), several radii.
TEST(Cavity, DeviceMatchesTheReference) {
  const HeightField f = test::noise(40, 28, 11);
  for (Borders b : {Borders::wrap, Borders::clamp})
    for (int radius : {1, 3, 9}) {
      SCOPED_TRACE("radius " + std::to_string(radius) + " wrap " +
                   std::to_string(b == Borders::wrap));
      BakeSpec s = cavity_spec(40, b, radius);
      s.depth = 0.2;
      test::expect_device_matches_reference(f, s, 1e-4);
    }
}

// Wrap: a rolled map gives the rolled cavity (the seam is like any other texel).
TEST(Cavity, WrapIsSeamless) {
  BakeSpec s = cavity_spec(32, Borders::wrap, 3);
  s.depth = 0.1;
  test::expect_wrap_seamless(test::bumps(32, 32), s, 11, 5, 1e-5);
}

// The spec: cavity.radius is a field (range refused with its name, default 4, in the
// normalised spec); the file: one channel Y, EXR as baked, 16-bit with its maximum in the header.
TEST(Cavity, ASpecFieldAndAFileLikeEveryMap) {
  EXPECT_EQ(parse_spec(json{{"outputs", {"cavity"}}}).params.integer("cavity.radius"), 4);
  EXPECT_EQ(parse_spec(json::object()).to_json()["cavity"]["radius"], 4);
  try {
    parse_spec(json{{"cavity", {{"radius", 0}}}});
    FAIL() << "radius 0 accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "cavity.radius");
  }
  const HeightField f = test::bumps(32, 32);
  BakeSpec s = cavity_spec(32, Borders::wrap, 2);
  s.depth = 0.1;
  const MapImage m = bake_cavity(f, s);
  ASSERT_EQ(m.name, "cavity");
  ASSERT_EQ(m.channel_names, std::vector<std::string>{"Y"});
  s.format.type = io::PixelType::float32;
  EXPECT_EQ(io::decode_map(encode_map_file(m, s, "d").bytes, "cavity.exr").pixels, m.pixels);
  s.format.file = io::FileFormat::png16;
  const EncodedFile png = encode_map_file(m, s, "d");
  const MapImage stored = io::decode_map(png.bytes, png.file);
  const double c_max = std::stod(stored.attributes.at("hbake:cavity_max"));
  EXPECT_GT(c_max, 0.0);
  for (std::size_t i = 0; i < m.pixels.size(); ++i)
    ASSERT_NEAR(stored.pixels[i], 0.5 + 0.5 * m.pixels[i] / c_max, 1.0 / 65535);
}

}  // namespace
}  // namespace hbake
