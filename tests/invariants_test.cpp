// Invariants of the baked maps, property style over random maps with fixed seeds, for every
// horizon algorithm (docs/numerics.md states each tolerance per algorithm and why): symmetry,
// resolution independence, depth -> 0, monotone occlusion, seamless wrap, determinism.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "algorithm_params.hpp"
#include "bake/engine.hpp"
#include "map_checks.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

const std::vector<MapKind> kVectorMaps = {MapKind::normal, MapKind::shadowed_normal, MapKind::ao,
                                          MapKind::bent_normal};

const char* border_name(Borders b) {
  return b == Borders::wrap ? "wrap" : "clamp";
}

BakeSpec spec_with(Algorithm algorithm, Borders b, double depth, int directions = 16,
                   int steps = 64) {
  BakeSpec s;
  s.outputs = kVectorMaps;
  s.borders = b;
  s.depth = depth;
  s.quality = Quality::custom;
  s.horizon.algorithm = algorithm;
  s.horizon.directions = directions;
  s.horizon.steps = steps;  // the march's
  return s;
}

// Instantiated for every algorithm: the maps here are small enough for the CPU reference.
class Invariants : public ::testing::TestWithParam<Algorithm> {
 protected:
  BakeSpec spec_with(Borders b, double depth, int directions = 16, int steps = 64) const {
    return hbake::spec_with(GetParam(), b, depth, directions, steps);
  }
};

// Instantiated for the device algorithms only: 1024^2 x 16 directions by the CPU reference
// would take about 20 minutes here (7e-5 s per texel and direction on this smooth wrap map,
// whose walks run far before the early-exit bound ends them).
class LargeMapInvariants : public Invariants {};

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

struct Difference {
  double max = 0.0, mean = 0.0;
};

// |t(map of f) - map of t(f)| over every texel and channel of one map.
Difference transform_difference(const MapImage& a, const MapImage& o, const Transform& t) {
  const int ch = a.channels();
  Difference d;
  for (int r = 0; r < a.height; ++r)
    for (int c = 0; c < a.width; ++c) {
      const auto [c2, r2] = t.place(c, r, a.width, a.height);
      float v[3] = {};
      std::copy_n(&a.pixels[(static_cast<std::size_t>(r) * a.width + c) * ch], ch, v);
      if (ch == 3) t.vector(v);
      for (int k = 0; k < ch; ++k) {
        const double e =
            std::abs(v[k] - o.pixels[(static_cast<std::size_t>(r2) * o.width + c2) * ch + k]);
        d.max = std::max(d.max, e);
        d.mean += e;
      }
    }
  d.mean /= static_cast<double>(a.pixels.size());
  return d;
}

// Worst difference over 3 random 16x16 maps, both borders, the three transforms, every map.
Difference worst_transform_difference(Engine& engine, Algorithm algorithm, int directions) {
  Difference worst;
  for (std::uint32_t seed : {1u, 2u, 3u})
    for (Borders b : {Borders::wrap, Borders::clamp}) {
      const HeightField f = test::noise(16, 16, seed);  // square: the march range is symmetric
      // D = 16 (and 4): the azimuths map onto themselves under each transform.
      const BakeSpec spec = spec_with(algorithm, b, 0.2, directions);
      const BakeOutput base = engine.bake(f, spec);
      for (const Transform& t : kTransforms) {
        const BakeOutput out = engine.bake(transformed(f, t), spec);
        for (std::size_t m = 0; m < base.maps.size(); ++m) {
          const Difference d = transform_difference(base.maps[m], out.maps[m], t);
          worst.max = std::max(worst.max, d.max);
          worst.mean = std::max(worst.mean, d.mean);
        }
      }
    }
  return worst;
}

TEST_P(Invariants, RotatingOrMirroringTheMapTransformsEveryMap) {
  Engine engine;
  switch (GetParam()) {
    case Algorithm::march:
      // The transformed rays are the same rays; only float rounding of their directions and
      // of the sample offsets differs.
      EXPECT_LE(worst_transform_difference(engine, Algorithm::march, 16).max, 2e-5);
      break;
    case Algorithm::exact:
      // The same rays in double precision: rounding to float only.
      EXPECT_LE(worst_transform_difference(engine, Algorithm::exact, 16).max, 1e-6);
      break;
    case Algorithm::sweep: {
      // Diagonal azimuths (D = 4: 45, 135, 225, 315 degrees): the sweep lines pass through
      // texel centres in every row, so each transform maps the lines onto lines and the
      // sweep must be as symmetric as the march.
      const Difference diagonal = worst_transform_difference(engine, Algorithm::sweep, 4);
      EXPECT_LE(diagonal.max, 2e-5);
      // Other azimuths: a transform moves the lines by a fraction of a texel relative to the
      // texels (lines sit at j + s r for integer j, and s (n - 1) is no integer), so a texel's
      // horizon comes from other lines, and each map differs by the change in line-sampling
      // error (docs/numerics.md; these maps have a relief of up to 3.2 texels per texel).
      const Difference oblique = worst_transform_difference(engine, Algorithm::sweep, 16);
      EXPECT_LE(oblique.max, 0.15);
      EXPECT_LE(oblique.mean, 5e-3);
      std::printf("sweep: D = 4 max %.2e; D = 16 max %.2e, mean %.2e\n", diagonal.max, oblique.max,
                  oblique.mean);
      break;
    }
  }
}

TEST_P(LargeMapInvariants, ResolutionIndependence) {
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
    std::printf("%s %s: max %.2e, mean %.2e\n", algorithm_name(GetParam()), a.name.c_str(), worst,
                mean);
  }
}

TEST_P(Invariants, VanishingDepthGivesTheNormalContinuously) {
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

// Raising one texel q of random 20x20 maps (both borders, 3 seeds, 3 texels each) never raises
// ao or c.N elsewhere by more than 1e-6; returns what broke that, empty if nothing did.
std::string occlusion_rises(Engine& engine, Algorithm algorithm) {
  std::string seen;
  double worst = 0.0;
  int count = 0;
  for (Borders b : {Borders::wrap, Borders::clamp})
    for (std::uint32_t seed : {4u, 5u, 6u}) {
      const int n = 20;
      const HeightField f = test::noise(n, n, seed);
      const BakeSpec spec = spec_with(algorithm, b, 0.3);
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
            const float* nn = &base.maps[0].pixels[3 * i];
            auto dot = [&](const MapImage& m) {
              return nn[0] * m.pixels[3 * i] + nn[1] * m.pixels[3 * i + 1] +
                     nn[2] * m.pixels[3 * i + 2];
            };
            const double rise = std::max(out.maps[2].pixels[i] - base.maps[2].pixels[i],
                                         dot(out.maps[1]) - dot(base.maps[1]));
            if (rise <= 1e-6) continue;
            ++count;
            if (rise > worst) {
              worst = rise;
              seen = std::string(border_name(b)) + " seed " + std::to_string(seed) + ", raising (" +
                     std::to_string(qc) + ", " + std::to_string(qr) + ") raises ao or c.N at (" +
                     std::to_string(c) + ", " + std::to_string(r) + ") by " + std::to_string(rise);
            }
          }
      }
    }
  return count == 0 ? "" : std::to_string(count) + " texels, worst: " + seen;
}

TEST_P(Invariants, RaisingATexelNeverIncreasesOcclusionElsewhere) {
  // Raising q lifts the bilinear surface around q: every horizon through it can only rise.
  // Texels whose normal uses q (q and its 4-neighbours) are excluded: their N changes.
  Engine engine;
  if (GetParam() != Algorithm::sweep) {
    EXPECT_EQ(occlusion_rises(engine, GetParam()), "");
    return;
  }
  // The sweep's horizons on each line are exact, hence monotone: a texel taking the slopes of
  // the lines beside it (sweep_sampling 1) must be monotone too.
  Engine line_slopes("any", EngineOptions{.sweep_sampling = 1});
  EXPECT_EQ(occlusion_rises(line_slopes, Algorithm::sweep), "") << "sweep_sampling 1";
  // Known engine defect (docs/numerics.md): the default sampling (3) sees each line's horizon
  // point from the texel; the line chose that point as the highest seen from its own sample,
  // and raising q can make the line choose another point that the texel sees lower.
  test::end_with_known_defect(
      "sweep: the default sampling (both lines' horizon points seen from the texel) is not "
      "monotone: raising a texel can lower other texels' horizons",
      occlusion_rises(engine, Algorithm::sweep));
}

TEST_P(Invariants, WrapMapsContinueAcrossTheirEdgesAsInside) {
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

// How many values of `out` differ from `ref`, and by how much at most ("" when bit-identical).
std::string bit_differences(const BakeOutput& ref, const BakeOutput& out) {
  std::string seen;
  for (std::size_t m = 0; m < ref.maps.size(); ++m) {
    int n = 0;
    double worst = 0.0;
    for (std::size_t i = 0; i < ref.maps[m].pixels.size(); ++i)
      if (ref.maps[m].pixels[i] != out.maps[m].pixels[i]) {
        ++n;
        worst = std::max(
            worst, static_cast<double>(std::abs(ref.maps[m].pixels[i] - out.maps[m].pixels[i])));
      }
    if (n > 0)
      seen += ref.maps[m].name + ": " + std::to_string(n) + " values, up to " +
              test::short_number(worst) + "; ";
  }
  return seen;
}

TEST_P(Invariants, BitIdenticalAcrossRunsChunksAndLanes) {
  // On one device the result does not depend on how the work is cut: same bits for any lane
  // width (march weights depend on the ray offset only; each sweep line has its own pre-roll)
  // and any chunk size (slice sums are added per fixed direction group; sweep batches are made
  // of whole groups). Across devices: see docs/numerics.md.
  const Algorithm algorithm = GetParam();
  for (Borders b : {Borders::wrap, Borders::clamp}) {
    const HeightField f = test::noise(37, 23, 12);  // width no multiple of any lane count
    BakeSpec spec = spec_with(b, 0.3, 24, 48);
    spec.outputs.push_back(MapKind::horizon);
    spec.outputs.push_back(MapKind::rnm);
    Engine reference_engine("any", {1, 1'000'000'000});
    const BakeOutput ref = reference_engine.bake(f, spec);
    // Reruns (the exact path: its worker threads take rows in any order).
    for (int run = 0; run < 2; ++run)
      EXPECT_EQ(bit_differences(ref, reference_engine.bake(f, spec)), "")
          << "rerun, " << border_name(b);
    if (algorithm == Algorithm::exact) continue;  // engine options do not reach the CPU path
    if (algorithm == Algorithm::march) {
      for (int lanes : {1, 4, 8, 16})
        for (std::int64_t chunk : {std::int64_t{37 * 48 * 3}, std::int64_t{37 * 48 * 8 * 5},
                                   std::int64_t{1'000'000'000}}) {
          Engine engine("any", {lanes, chunk});
          EXPECT_EQ(bit_differences(ref, engine.bake(f, spec)), "")
              << border_name(b) << " lanes " << lanes << " chunk " << chunk;
        }
      continue;
    }
    // The sweep: lines are packed into lanes; directions are swept in batches
    // (EngineOptions::sweep_batch, default one group of HB_DIR_GROUP) before each integration
    // launch.
    for (int lanes : {4, 8, 16}) {
      Engine engine("any", {.lanes = lanes});
      EXPECT_EQ(bit_differences(ref, engine.bake(f, spec)), "")
          << border_name(b) << " lanes " << lanes;
    }
    for (int batch : {1, 3, 9, 16, 24, 100}) {
      Engine engine("any", {.lanes = 1, .sweep_batch = batch});
      EXPECT_EQ(bit_differences(ref, engine.bake(f, spec)), "")
          << border_name(b) << " batch " << batch;
    }
    // A direction count that is no multiple of the group (22 = 5 x 4 + 2), lanes and batches
    // together.
    static_assert(22 % HB_DIR_GROUP != 0);
    BakeSpec odd = spec;
    odd.horizon.directions = 22;
    const BakeOutput odd_ref = reference_engine.bake(f, odd);
    for (int lanes : {1, 8})
      for (int batch : {1, 8, 12, 16, 20}) {
        Engine engine("any", {.lanes = lanes, .sweep_batch = batch});
        EXPECT_EQ(bit_differences(odd_ref, engine.bake(f, odd)), "")
            << border_name(b) << " D = 22, lanes " << lanes << " batch " << batch;
      }
  }
}

INSTANTIATE_TEST_SUITE_P(Algorithms, Invariants,
                         ::testing::Values(Algorithm::sweep, Algorithm::march, Algorithm::exact),
                         test::algorithm_param_name);
INSTANTIATE_TEST_SUITE_P(Algorithms, LargeMapInvariants,
                         ::testing::Values(Algorithm::sweep, Algorithm::march),
                         test::algorithm_param_name);

}  // namespace
}  // namespace hbake
