// Invariants of the baked maps, property style over random maps with fixed seeds
// (docs/numerics.md states each tolerance and why): symmetry, resolution independence,
// depth -> 0, monotone occlusion, seamless wrap, determinism.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <vector>

#include "bake/engine.hpp"
#include "map_checks.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

const std::vector<MapKind> kVectorMaps = {MapKind::normal, MapKind::shadowed_normal, MapKind::ao,
                                          MapKind::bent_normal};

BakeSpec spec_with(Borders b, double depth, int directions = 16, int steps = 64) {
  BakeSpec s;
  s.outputs = kVectorMaps;
  s.borders = b;
  s.depth = depth;
  s.quality = Quality::custom;
  s.horizon.algorithm = Algorithm::march;
  s.horizon.directions = directions;
  s.horizon.steps = steps;
  return s;
}

// An image transform: where texel (col,row) of a w x h map goes, and what a tangent-space
// vector becomes.
struct Transform {
  const char* name;
  bool swaps;  // width and height exchange
  std::function<std::pair<int, int>(int, int, int, int)> place;
  std::function<void(float*)> vector;
};

const Transform kTransforms[] = {
    // 90 degrees counter-clockwise: (x, y) -> (-y, x) with y up the image.
    {"rotate 90", true,
     [](int c, int r, int w, int) {
       return std::pair{r, w - 1 - c};
     },
     [](float* v) {
       const float x = v[0];
       v[0] = -v[1];
       v[1] = x;
     }},
    {"mirror x", false,
     [](int c, int r, int w, int) {
       return std::pair{w - 1 - c, r};
     },
     [](float* v) { v[0] = -v[0]; }},
    {"mirror y", false,
     [](int c, int r, int, int h) {
       return std::pair{c, h - 1 - r};
     },
     [](float* v) { v[1] = -v[1]; }},
};

HeightField transformed(const HeightField& f, const Transform& t) {
  HeightField g;
  g.width = t.swaps ? f.height : f.width;
  g.height = t.swaps ? f.width : f.height;
  g.values.resize(f.values.size());
  for (int r = 0; r < f.height; ++r)
    for (int c = 0; c < f.width; ++c) {
      const auto [c2, r2] = t.place(c, r, f.width, f.height);
      g.values[static_cast<std::size_t>(r2) * g.width + c2] = f.at(c, r);
    }
  return g;
}

TEST(Invariants, RotatingOrMirroringTheMapTransformsEveryMap) {
  Engine engine;
  for (std::uint32_t seed : {1u, 2u, 3u})
    for (Borders b : {Borders::wrap, Borders::clamp}) {
      const HeightField f = test::noise(16, 16, seed);  // square: the march range is symmetric
      const BakeSpec spec = spec_with(b, 0.2);          // D = 16: the azimuths map onto themselves
      const BakeOutput base = engine.bake(f, spec);
      for (const Transform& t : kTransforms) {
        const BakeOutput out = engine.bake(transformed(f, t), spec);
        for (std::size_t m = 0; m < base.maps.size(); ++m) {
          const MapImage& a = base.maps[m];
          const MapImage& o = out.maps[m];
          const int ch = a.channels();
          double worst = 0.0;
          for (int r = 0; r < f.height; ++r)
            for (int c = 0; c < f.width; ++c) {
              const auto [c2, r2] = t.place(c, r, f.width, f.height);
              float v[3] = {};
              std::copy_n(&a.pixels[(static_cast<std::size_t>(r) * f.width + c) * ch], ch, v);
              if (ch == 3) t.vector(v);
              for (int k = 0; k < ch; ++k)
                worst = std::max(
                    worst,
                    static_cast<double>(std::abs(
                        v[k] - o.pixels[(static_cast<std::size_t>(r2) * o.width + c2) * ch + k])));
            }
          // The transformed rays are the same rays; only float rounding of their directions
          // and of the sample offsets differs.
          EXPECT_LE(worst, 2e-5) << t.name << ", " << a.name << ", seed " << seed;
        }
      }
    }
}

TEST(Invariants, ResolutionIndependence) {
  // One analytic periodic surface baked at 256^2 and 1024^2 (depth is in units of the width,
  // so the geometry is the same); the 1024^2 maps averaged over 4x4 blocks must match.
  auto surface = [](int n) {
    return test::make_field(n, n, [n](int c, int r) {
      const double u = (c + 0.5) / n, v = (r + 0.5) / n, tau = 2 * std::numbers::pi;
      return static_cast<float>(0.5 + 0.2 * std::sin(tau * u) * std::cos(2 * tau * v) +
                                0.1 * std::cos(tau * (u + v)));
    });
  };
  Engine engine;
  const BakeSpec spec = spec_with(Borders::wrap, 0.05, 16, 64);
  const BakeOutput coarse = engine.bake(surface(256), spec);
  const BakeOutput fine = engine.bake(surface(1024), spec);
  for (std::size_t m = 1; m < 3; ++m) {  // shadowed_normal, ao
    const MapImage& a = coarse.maps[m];
    const MapImage& b = fine.maps[m];
    const int ch = a.channels();
    double worst = 0.0, mean = 0.0;
    for (int r = 0; r < 256; ++r)
      for (int c = 0; c < 256; ++c)
        for (int k = 0; k < ch; ++k) {
          double sum = 0.0;
          for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j)
              sum += b.pixels[(static_cast<std::size_t>(4 * r + i) * 1024 + 4 * c + j) * ch + k];
          const double d =
              std::abs(sum / 16.0 - a.pixels[(static_cast<std::size_t>(r) * 256 + c) * ch + k]);
          worst = std::max(worst, d);
          mean += d;
        }
    mean /= 256.0 * 256.0 * ch;
    EXPECT_LE(worst, 2e-3) << a.name;
    EXPECT_LE(mean, 5e-4) << a.name;
  }
}

TEST(Invariants, VanishingDepthGivesTheNormalContinuously) {
  Engine engine;
  const HeightField f = test::noise(24, 24, 8);
  double previous = 1.0;
  for (double depth : {1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6}) {
    const BakeOutput out = engine.bake(f, spec_with(Borders::wrap, depth));
    ASSERT_TRUE(test::maps_are_sound(out.maps));
    const auto& n = out.maps[0].pixels;
    const auto& c = out.maps[1].pixels;
    const auto& ao = out.maps[2].pixels;
    double deviation = 0.0;  // max over texels of |c - N| and 1 - ao
    for (std::size_t i = 0; i < ao.size(); ++i) {
      deviation = std::max(deviation, 1.0 - ao[i]);
      for (int a = 0; a < 3; ++a)
        deviation = std::max(deviation, static_cast<double>(std::abs(c[3 * i + a] - n[3 * i + a])));
    }
    // Continuity: no jump at small depths; the deviation shrinks with the depth, at least
    // linearly (slopes scale with depth; ao and c are smooth functions of the slopes).
    EXPECT_LE(deviation, previous) << depth;
    EXPECT_LE(deviation, 30.0 * depth) << depth;
    previous = deviation;
  }
}

TEST(Invariants, RaisingATexelNeverIncreasesOcclusionElsewhere) {
  // Raising q lifts the bilinear surface around q: every horizon through it can only rise.
  // Texels whose normal uses q (q and its 4-neighbours) are excluded: their N changes.
  Engine engine;
  for (Borders b : {Borders::wrap, Borders::clamp})
    for (std::uint32_t seed : {4u, 5u, 6u}) {
      const int n = 20;
      const HeightField f = test::noise(n, n, seed);
      const BakeSpec spec = spec_with(b, 0.3);
      const BakeOutput base = engine.bake(f, spec);
      std::mt19937 rng(seed);
      for (int trial = 0; trial < 3; ++trial) {
        const int qc = static_cast<int>(rng() % n), qr = static_cast<int>(rng() % n);
        HeightField g = f;
        g.values[static_cast<std::size_t>(qr) * n + qc] += 0.5f;
        const BakeOutput out = engine.bake(g, spec);
        for (int r = 0; r < n; ++r)
          for (int c = 0; c < n; ++c) {
            const int dc = std::abs(c - qc), dr = std::abs(r - qr);
            const bool wraps = b == Borders::wrap;
            const int dcw = wraps ? std::min(dc, n - dc) : dc,
                      drw = wraps ? std::min(dr, n - dr) : dr;
            if (dcw + drw <= 1) continue;
            const std::size_t i = static_cast<std::size_t>(r) * n + c;
            EXPECT_LE(out.maps[2].pixels[i], base.maps[2].pixels[i] + 1e-6) << c << "," << r;
            const float* nn = &base.maps[0].pixels[3 * i];
            auto dot = [&](const MapImage& m) {
              return nn[0] * m.pixels[3 * i] + nn[1] * m.pixels[3 * i + 1] +
                     nn[2] * m.pixels[3 * i + 2];
            };
            EXPECT_LE(dot(out.maps[1]), dot(base.maps[1]) + 1e-6) << c << "," << r;
          }
      }
    }
}

TEST(Invariants, WrapMapsContinueAcrossTheirEdgesAsInside) {
  // For a smooth periodic surface the step from the last column to the first (and the last
  // row to the first) is no larger than the largest step between neighbours inside.
  Engine engine;
  const int w = 48, h = 32;
  const BakeOutput out = engine.bake(test::bumps(w, h), spec_with(Borders::wrap, 0.1));
  for (const MapImage& m : out.maps) {
    const int ch = m.channels();
    auto at = [&](int c, int r, int k) {
      return m.pixels[(static_cast<std::size_t>(r) * w + c) * ch + k];
    };
    double inside_x = 0, seam_x = 0, inside_y = 0, seam_y = 0;
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c)
        for (int k = 0; k < ch; ++k) {
          const double dx = std::abs(at((c + 1) % w, r, k) - at(c, r, k));
          const double dy = std::abs(at(c, (r + 1) % h, k) - at(c, r, k));
          (c == w - 1 ? seam_x : inside_x) = std::max(c == w - 1 ? seam_x : inside_x, dx);
          (r == h - 1 ? seam_y : inside_y) = std::max(r == h - 1 ? seam_y : inside_y, dy);
        }
    EXPECT_LE(seam_x, inside_x * 1.05 + 1e-6) << m.name;
    EXPECT_LE(seam_y, inside_y * 1.05 + 1e-6) << m.name;
  }
}

TEST(Invariants, BitIdenticalAcrossRunsChunksAndLanes) {
  // On one device the result does not depend on how the work is cut: same bits for any lane
  // width (march weights depend on the ray offset only) and any chunk size (slice sums are
  // added per fixed direction group). Across devices: see docs/numerics.md.
  for (Borders b : {Borders::wrap, Borders::clamp}) {
    const HeightField f = test::noise(37, 23, 12);  // width no multiple of any lane count
    BakeSpec spec = spec_with(b, 0.3, 24, 48);
    spec.outputs.push_back(MapKind::horizon);
    spec.outputs.push_back(MapKind::rnm);
    Engine reference_engine("any", {1, 1'000'000'000});
    const BakeOutput ref = reference_engine.bake(f, spec);
    const BakeOutput again = reference_engine.bake(f, spec);
    for (std::size_t m = 0; m < ref.maps.size(); ++m)
      ASSERT_EQ(ref.maps[m].pixels, again.maps[m].pixels) << "rerun " << ref.maps[m].name;
    for (int lanes : {1, 4, 8, 16})
      for (std::int64_t chunk : {std::int64_t{37 * 48 * 3}, std::int64_t{37 * 48 * 8 * 5},
                                 std::int64_t{1'000'000'000}}) {
        Engine engine("any", {lanes, chunk});
        const BakeOutput out = engine.bake(f, spec);
        for (std::size_t m = 0; m < ref.maps.size(); ++m)
          ASSERT_EQ(ref.maps[m].pixels, out.maps[m].pixels)
              << ref.maps[m].name << " lanes " << lanes << " chunk " << chunk;
      }
  }
}

}  // namespace
}  // namespace hbake
