// The march's local search bound (search_bound.hpp) from its definition: beyond T(p), no point
// of the bilinear surface, in any direction, rises to H(p) + t tan(e). Checked by sampling rays
// densely past the bound on maps with a tall peak (where the global bound is loose), cliffs and
// noise, both borders; and the bound is tighter than the global one where the map allows it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "bake/search_bound.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

std::vector<float> texel_units(const HeightField& f, double depth) {
  std::vector<float> h(f.values.size());
  for (std::size_t i = 0; i < h.size(); ++i)
    h[i] = static_cast<float>(f.values[i] * depth * f.width);
  return h;
}

double surface(const std::vector<float>& h, int w, int hh, bool wrap, double x, double y) {
  auto at = [&](long long c, long long r) {
    if (wrap) {
      c = ((c % w) + w) % w;
      r = ((r % hh) + hh) % hh;
    } else {
      c = std::clamp<long long>(c, 0, w - 1);
      r = std::clamp<long long>(r, 0, hh - 1);
    }
    return static_cast<double>(h[static_cast<std::size_t>(r) * w + c]);
  };
  const double fx = std::floor(x), fy = std::floor(y);
  const auto i = static_cast<long long>(fx), j = static_cast<long long>(fy);
  const double wx = x - fx, wy = y - fy;
  return (at(i, j) * (1 - wx) + at(i + 1, j) * wx) * (1 - wy) +
         (at(i, j + 1) * (1 - wx) + at(i + 1, j + 1) * wx) * wy;
}

TEST(SearchBound, NothingBeyondTheBoundRisesToTheLowestLight) {
  // A low map with one tall peak: the global bound (H_max - H(p)) / s is the peak's for every
  // texel; far from the peak the local one is much shorter.
  const HeightField peak = test::make_field(64, 48, [](int c, int r) {
    const double d = std::hypot(c - 50.0, r - 10.0);
    return static_cast<float>(0.05 * std::sin(0.4 * c) * std::cos(0.3 * r) + 0.05 +
                              std::max(0.0, 1.0 - d / 4.0));
  });
  struct Case {
    const char* name;
    HeightField field;
    double depth;
  };
  const std::vector<Case> cases = {{"peak", peak, 0.2},
                                   {"noise", test::noise(40, 40, 3), 0.05},
                                   {"step", test::step(32, 24), 0.1}};
  for (const Case& c : cases)
    for (bool wrap : {true, false})
      for (double e_deg : {10.0, 25.0, 60.0}) {
        SCOPED_TRACE(std::string(c.name) + (wrap ? " wrap " : " clamp ") + std::to_string(e_deg));
        const int w = c.field.width, h = c.field.height;
        const std::vector<float> heights = texel_units(c.field, c.depth);
        const double s = std::tan(e_deg * std::numbers::pi / 180.0);
        const std::vector<float> limit = local_search_limits(heights, w, h, wrap, s);
        const double top = *std::max_element(heights.begin(), heights.end());
        double tighter = 0;
        for (int y = 0; y < h; y += 3)
          for (int x = 0; x < w; x += 3) {
            const std::size_t i = static_cast<std::size_t>(y) * w + x;
            const double h0 = heights[i], global = (top - h0) / s;
            ASSERT_LE(limit[i], global * (1 + 1e-6) + 1e-6);
            tighter += global - limit[i];
            for (int k = 0; k < 48; ++k) {
              const double phi = 2 * std::numbers::pi * (k + 0.5) / 48;
              for (double t = limit[i]; t <= global + 1.0; t += 0.125) {
                const double px = x + t * std::cos(phi), py = y - t * std::sin(phi);
                if (!wrap && (px < 0 || py < 0 || px > w - 1 || py > h - 1)) break;
                ASSERT_LT(surface(heights, w, h, wrap, px, py), h0 + t * s + 1e-4)
                    << "texel " << x << "," << y << " azimuth " << k << " t " << t << " limit "
                    << limit[i];
              }
            }
          }
        // At 25 degrees and up the peak's global bound (27 texels and less) is shorter than the
        // map, so texels far from it get a much shorter local one.
        if (std::string(c.name) == "peak" && e_deg >= 25.0) {
          EXPECT_GT(tighter, 0.0) << "the bound is tighter";
        }
      }
}

}  // namespace
}  // namespace hbake
