// Checks every surface map (a map with its own kernel over the heights: curvature, cavity) must
// pass: the device kernel (float) against the CPU reference (double, the exact path), and a
// wrapped map's seam being like any other texel.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <utility>

#include "bake/engine.hpp"
#include "bake/maps.hpp"

namespace hbake::test {

// The one map `spec` asks for, baked by a fresh engine.
inline MapImage bake_one_map(const HeightField& f, const BakeSpec& spec) {
  Engine engine;
  BakeOutput out = engine.bake(f, spec);
  EXPECT_EQ(out.maps.size(), 1u);
  return std::move(out.maps.front());
}

// Texel by texel within `tolerance` of the reference's largest |value|.
inline void expect_device_matches_reference(const HeightField& f, BakeSpec spec, double tolerance) {
  const MapImage dev = bake_one_map(f, spec);
  spec.horizon.algorithm = Algorithm::exact;
  const MapImage ref = bake_one_map(f, spec);
  ASSERT_EQ(dev.pixels.size(), ref.pixels.size());
  const double scale = max_abs_value(ref);
  ASSERT_GT(scale, 0.0);
  for (std::size_t i = 0; i < ref.pixels.size(); ++i)
    ASSERT_NEAR(dev.pixels[i], ref.pixels[i], tolerance * scale) << "texel " << i;
}

// Wrap: the map of `f` rolled by (dc, dr) is the map of `f` rolled the same way, within
// `tolerance`.
inline void expect_wrap_seamless(const HeightField& f, const BakeSpec& spec, int dc, int dr,
                                 double tolerance) {
  const int w = f.width, h = f.height;
  HeightField rolled = f;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      rolled.values[static_cast<std::size_t>(r) * w + c] = f.at((c + dc) % w, (r + dr) % h);
  const MapImage a = bake_one_map(f, spec), b = bake_one_map(rolled, spec);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      ASSERT_NEAR(b.pixels[static_cast<std::size_t>(r) * w + c],
                  a.pixels[static_cast<std::size_t>((r + dr) % h) * w + (c + dc) % w], tolerance)
          << c << "," << r;
}

}  // namespace hbake::test
