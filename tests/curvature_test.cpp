// The curvature map (maps.cpp "curvature"): the signed mean curvature of z = H(x, y), H in
// texel units, convex positive. Checked against analytic surfaces (a sphere cap, whose mean
// curvature is 1/R everywhere; a paraboloid, which the quadratic fit reproduces exactly), the
// double-precision CPU reference (the exact path), and through the whole bake: encoded, stored
// and previewed like every map.
#include <gtest/gtest.h>

#include <cmath>

#include "bake/engine.hpp"
#include "bake/map_file.hpp"
#include "bake/preview.hpp"
#include "io/map_writer.hpp"
#include "surface_map_checks.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

// Heights given directly in texel units: depth = 1 / width makes H = h.
BakeSpec curvature_spec(int width, Borders b, int radius) {
  BakeSpec s;
  s.outputs = {MapKind::curvature};
  s.depth = 1.0 / width;
  s.borders = b;
  s.params.set("curvature.radius", radius);
  return s;
}

MapImage bake_curvature(const HeightField& f, const BakeSpec& s) {
  return test::bake_one_map(f, s);
}

// A sphere of radius R texels, cut at its equator: mean curvature 1/R at every texel of the
// cap. The fit over a window of half-width r sees the sphere's higher-order terms: its error
// grows as the slope steepens, so the check stops where the window is well inside the cap.
TEST(Curvature, SphereCapGivesOneOverRadius) {
  const int n = 96;
  const double R = 40.0, cx = 47.5, cy = 47.5;
  const HeightField f = test::make_field(n, n, [&](int c, int r) {
    const double d2 = (c - cx) * (c - cx) + (r - cy) * (r - cy);
    return static_cast<float>(d2 < R * R ? std::sqrt(R * R - d2) : 0.0);
  });
  for (int radius : {1, 2}) {
    const MapImage k = bake_curvature(f, curvature_spec(n, Borders::clamp, radius));
    double worst_inner = 0.0;
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        const double d = std::hypot(c - cx, r - cy);
        const double v = k.pixels[static_cast<std::size_t>(r) * n + c];
        if (d < 0.6 * R) worst_inner = std::max(worst_inner, std::abs(v * R - 1.0));
      }
    // Top: 1/R to the fit's error 1/(4 R^2) relative (r = 1); within 0.6 R: 1 %.
    const double top = k.pixels[static_cast<std::size_t>(47) * n + 47];
    EXPECT_NEAR(top * R, 1.0, 2e-3) << "radius " << radius;
    EXPECT_LT(worst_inner, 1e-2) << "radius " << radius;
  }
}

// z = -(x^2 + y^2) / (2 R): a quadratic, fitted exactly at any radius and at the clamp border
// (the window moves inside the map); k = (2 + Hx^2 + Hy^2) / (2 R (1 + Hx^2 + Hy^2)^(3/2)).
// What remains is the heights' own float rounding (about 2e-6 texels at these heights),
// amplified by the second difference: 3e-4 relative at radius 1, less at larger radii.
TEST(Curvature, ParaboloidIsExactEverywhere) {
  const int n = 48;
  const double R = 30.0, cx = 20.0, cy = 26.0;
  const HeightField f = test::make_field(n, n, [&](int c, int r) {
    const double x = c - cx, y = cy - r;
    return static_cast<float>(-(x * x + y * y) / (2.0 * R));
  });
  for (int radius : {1, 3}) {
    const MapImage k = bake_curvature(f, curvature_spec(n, Borders::clamp, radius));
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        const double hx = -(c - cx) / R, hy = -(cy - r) / R, g = 1 + hx * hx + hy * hy;
        const double want = (2 + hx * hx + hy * hy) / (2 * R * g * std::sqrt(g));
        ASSERT_NEAR(k.pixels[static_cast<std::size_t>(r) * n + c], want, 3e-4 * want)
            << "radius " << radius << " texel " << c << "," << r;
      }
  }
}

TEST(Curvature, PlanesAreZeroAndPitsAreNegative) {
  const int n = 32;
  const MapImage plane =
      bake_curvature(test::plane(n, n, 0.5f, 0.01f, -0.02f), curvature_spec(n, Borders::clamp, 2));
  for (float v : plane.pixels) ASSERT_NEAR(v, 0.0f, 1e-5f);
  const HeightField pit = test::make_field(n, n, [&](int c, int r) {
    return static_cast<float>(0.02 * ((c - 15.5) * (c - 15.5) + (r - 15.5) * (r - 15.5)));
  });
  const MapImage k = bake_curvature(pit, curvature_spec(n, Borders::clamp, 1));
  for (float v : k.pixels) ASSERT_LT(v, 0.0f);
}

// The device kernel (float) against the CPU reference (double, the exact path) on noise, for
// both border rules and several radii.
TEST(Curvature, DeviceMatchesTheReference) {
  const HeightField f = test::noise(40, 28, 7);
  for (Borders b : {Borders::wrap, Borders::clamp})
    for (int radius : {1, 2, 5}) {
      SCOPED_TRACE("radius " + std::to_string(radius) + " wrap " +
                   std::to_string(b == Borders::wrap));
      BakeSpec s = curvature_spec(40, b, radius);
      s.depth = 0.2;
      test::expect_device_matches_reference(f, s, 1e-4);
    }
}

// Cliffs up to the engine's height limit (1e18 texel units) give finite curvature, on the
// device and in the reference (the slopes' squares alone would overflow float at 1e19).
TEST(Curvature, ExtremeReliefStaysFinite) {
  const int n = 16;
  const HeightField cliff = test::make_field(n, n, [](int c, int) { return c < 8 ? 0.0f : 1.0f; });
  for (double depth : {1e3, 1e16 / n})
    for (Algorithm a : {Algorithm::sweep, Algorithm::exact}) {
      BakeSpec s = curvature_spec(n, Borders::clamp, 2);
      s.depth = depth;
      s.horizon.algorithm = a;
      for (float v : bake_curvature(cliff, s).pixels) ASSERT_TRUE(std::isfinite(v)) << depth;
    }
}

// Wrap: a map that tiles has the same curvature across the seam as inside (a rolled map gives
// the rolled curvature).
TEST(Curvature, WrapIsSeamless) {
  BakeSpec s = curvature_spec(32, Borders::wrap, 2);
  s.depth = 0.1;
  test::expect_wrap_seamless(test::bumps(32, 32), s, 11, 5, 1e-5);
}

// Through the files: EXR keeps k as baked; a 16-bit file stores 0.5 + 0.5 k / k_max with k_max
// in the header; the preview shows it.
TEST(Curvature, StoredAndPreviewedLikeEveryMap) {
  const HeightField f = test::bumps(32, 32);
  BakeSpec s = curvature_spec(32, Borders::wrap, 1);
  s.depth = 0.1;
  s.outputs = {MapKind::curvature, MapKind::normal};
  Engine engine;
  const BakeOutput out = engine.bake(f, s);
  const MapImage& k = out.maps.front();
  ASSERT_EQ(k.name, "curvature");
  ASSERT_EQ(k.channel_names, std::vector<std::string>{"Y"});
  s.format.type = io::PixelType::float32;
  const MapImage exr = io::decode_map(encode_map_file(k, s, "d").bytes, "curvature.exr");
  EXPECT_EQ(exr.pixels, k.pixels);
  s.format.file = io::FileFormat::png16;
  const EncodedFile png = encode_map_file(k, s, "d");
  EXPECT_EQ(png.file, "curvature.png");
  const MapImage stored = io::decode_map(png.bytes, png.file);
  const double k_max = std::stod(stored.attributes.at("hbake:k_max"));
  EXPECT_NEAR(k_max, max_abs_value(k), 1e-6 * k_max);
  for (std::size_t i = 0; i < k.pixels.size(); ++i)
    ASSERT_NEAR(stored.pixels[i], 0.5 + 0.5 * k.pixels[i] / k_max, 1.0 / 65535);
  const MapImage preview = make_preview(out.maps, s);
  EXPECT_GT(preview.width, 2 * 32);  // curvature and normal tiles, then the lit render
}

}  // namespace
}  // namespace hbake
