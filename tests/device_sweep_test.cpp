// The sweep (horizon_sweep.cl) against brute force: along single profiles its slope is the
// brute-force maximum exactly; on random maps its horizons match the exact reference and a fine
// march (step 0.25 texel, full range) within stated tolerances, both borders, axis-aligned,
// diagonal and oblique azimuths; and its maps match the reference like the march's do.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "bake/device_layout.hpp"
#include "bake/engine.hpp"
#include "bake/engine_testing.hpp"
#include "bake/reference.hpp"
#include "cancel_check.hpp"
#include "common/error.hpp"
#include "test_maps.hpp"

namespace hbake {
namespace {

constexpr float kNone = -std::numeric_limits<float>::infinity();

BakeSpec spec_for(Borders borders, double depth) {
  BakeSpec s;
  s.borders = borders;
  s.depth = depth;
  s.quality = Quality::custom;
  s.horizon.algorithm = Algorithm::sweep;
  return s;
}

// Slope along a row profile toward +x (phase 0 of 4 azimuths: 0, 90, 180, 270 degrees), by
// brute force in the same float arithmetic as the kernel: (h_j - h_i) / (j - i).
float brute_row_slope(const std::vector<float>& h, int w, int row, int col, bool wrap, int sign) {
  float best = wrap ? 0.0f : kNone;
  for (int t = 1; t < (wrap ? w + 1 : w); ++t) {
    int c = col + sign * t;
    if (wrap) c = ((c % w) + w) % w;
    if (c < 0 || c >= w) break;
    best = std::max(best, (h[static_cast<std::size_t>(row) * w + c] -
                           h[static_cast<std::size_t>(row) * w + col]) /
                              static_cast<float>(t));
  }
  return best;
}

// The heights as the kernels read them (device_layout.hpp, laid out by layout.cl from one
// upload): padded rows whose guard columns follow the border rule, and the sweep's two walk
// frames in column strips of two lane widths — checked value by value from the layout's
// definition, for several lane widths, both borders, a guard wider than the map and odd sizes.
TEST(DeviceSweep, HeightsAreLaidOutOnTheDeviceAsTheLayoutStates) {
  auto source = [](int j, int guard, int n, bool wrap) {
    const int c = j - guard;
    return wrap ? ((c % n) + n) % n : std::clamp(c, 0, n - 1);
  };
  for (int lanes : {1, 4, 16}) {
    EngineOptions options;
    options.lanes = lanes;
    Engine engine("any", options);
    for (Borders b : {Borders::wrap, Borders::clamp})
      for (const auto& size : {std::pair{37, 23}, std::pair{5, 3}, std::pair{1, 9}}) {
        // Plain ints, not a structured binding: clang 14 (the asan preset) refuses to capture
        // those in the lambdas below.
        const int w = size.first, h = size.second;
        const bool wrap = b == Borders::wrap;
        SCOPED_TRACE(std::to_string(lanes) + " lanes, " + (wrap ? "wrap " : "clamp ") +
                     std::to_string(w) + "x" + std::to_string(h));
        const HeightField f = test::noise(w, h, 11);
        const auto l = testing::device_layouts(engine, f, spec_for(b, 0.05));
        const HbGrid& g = l.grid;
        ASSERT_EQ(g.guard, lanes + 1);
        auto texel = [&](int c, int r) {
          return l.texel_heights[static_cast<std::size_t>(r) * w + c];
        };
        // Padded rows.
        ASSERT_EQ(l.padded.size(), static_cast<std::size_t>(g.padded_stride) * h);
        int bad = 0;
        for (int r = 0; r < h; ++r)
          for (int j = 0; j < g.padded_stride; ++j)
            bad += l.padded[static_cast<std::size_t>(r) * g.padded_stride + j] !=
                   texel(source(j, g.guard, w, wrap), r);
        EXPECT_EQ(bad, 0) << "padded rows";
        // Strips of each frame: the map (row r, padded column j) and its transpose (row r = the
        // map's column r, padded column j = the map's row source(j)).
        for (bool transposed : {false, true}) {
          const int rows = transposed ? w : h, n = transposed ? h : w;
          const int stride = n + 2 * g.guard, strips = (stride + lanes - 1) / lanes;
          const auto& s = transposed ? l.strips_transposed : l.strips;
          ASSERT_EQ(s.size(), static_cast<std::size_t>(strips) * rows * 2 * lanes);
          bad = 0;
          std::size_t o = 0;
          for (int k = 0; k < strips; ++k)
            for (int r = 0; r < rows; ++r)
              for (int i = 0; i < 2 * lanes; ++i) {
                const int j = std::min(k * lanes + i, stride - 1);
                const int across = source(j, g.guard, n, wrap);
                bad += s[o++] != (transposed ? texel(r, across) : texel(across, r));
              }
          EXPECT_EQ(bad, 0) << (transposed ? "transposed strips" : "strips");
        }
      }
  }
}

// 1-D hull property: along rows (azimuths 0 and 180 degrees) texels sit on the lines and the
// profile is exact, so the sweep's slope must equal the brute-force maximum bit for bit.
TEST(DeviceSweep, RowProfilesEqualBruteForceMaximumExactly) {
  Engine engine;
  for (Borders b : {Borders::clamp, Borders::wrap}) {
    const HeightField f = test::noise(61, 7, 5);
    const BakeSpec spec = spec_for(b, 0.05);
    const auto slopes = testing::sweep_slopes(engine, f, spec, 4, 0.0);
    const auto h = texel_heights_f32(f, spec.depth);
    const std::size_t n = f.values.size();
    int mismatches = 0;
    for (int row = 0; row < f.height; ++row)
      for (int col = 0; col < f.width; ++col) {
        const std::size_t i = static_cast<std::size_t>(row) * f.width + col;
        const bool wrap = b == Borders::wrap;
        mismatches += slopes[0 * n + i] != brute_row_slope(h, f.width, row, col, wrap, +1);
        mismatches += slopes[2 * n + i] != brute_row_slope(h, f.width, row, col, wrap, -1);
      }
    EXPECT_EQ(mismatches, 0) << (b == Borders::wrap ? "wrap" : "clamp");
  }
}

double sin_of(double slope) {
  if (std::isinf(slope)) return slope < 0 ? -1.0 : 1.0;
  return slope / std::sqrt(1.0 + slope * slope);
}

// sin(theta_h) toward azimuths 2 pi j / k from a bake's horizon map (k channels per texel).
std::vector<float> horizon_map(Engine& engine, const HeightField& f, Borders b, double depth,
                               Algorithm algorithm, int k, int steps) {
  BakeSpec s = spec_for(b, depth);
  s.outputs = {MapKind::horizon};
  s.horizon.algorithm = algorithm;
  s.horizon.map_azimuths = k;
  s.horizon.steps = steps;
  return engine.bake(f, s).maps.at(0).pixels;
}

struct Stats {
  double rms = 0, max = 0, p99 = 0;
};

Stats stats(std::vector<double> d) {
  Stats st;
  for (double x : d) {
    st.rms += x * x;
    st.max = std::max(st.max, x);
  }
  st.rms = std::sqrt(st.rms / d.size());
  std::sort(d.begin(), d.end());
  st.p99 = d[static_cast<std::size_t>(0.99 * (d.size() - 1))];
  return st;
}

// Horizons (sin theta_h) of the sweep against a brute-force fine march (uniform steps of 1/4
// texel over the march's full range: two tile lengths with wrap, the chord with clamp) and
// against the exact reference, on random maps, both borders, 12 azimuths (every 30 degrees:
// axis-aligned, and oblique ones) and 8 (every 45: the diagonals).
//  - Axis-aligned: texels sit on the lines and the surface along a row is piecewise linear, so
//    the sweep is exact: within 1e-5 of the reference, at or above the march (which samples).
//  - Diagonal and oblique: the texel takes its horizon from the lines beside it, and the
//    bilinear surface between line samples is curved; measured (noise, bumps) rms 0.001-0.035,
//    99th percentile <= 0.1 (white noise with clamp borders is the worst). The fine march differs
//    from the reference by about a third of that, so the sweep error is mostly its own sampling,
//    and the bounds below hold for both.
TEST(DeviceSweep, HorizonsMatchFineMarchAndReference) {
  Engine engine;
  struct Map {
    const char* name;
    HeightField f;
    double depth;
  };
  for (const Map& m :
       {Map{"noise", test::noise(40, 32, 7), 0.02}, Map{"bumps", test::bumps(40, 32), 0.1}})
    for (Borders b : {Borders::wrap, Borders::clamp})
      for (int k : {8, 12}) {
        const int range = b == Borders::wrap ? 2 * 40 : 52;  // longest march range, texels
        const auto sweep = horizon_map(engine, m.f, b, m.depth, Algorithm::sweep, k, 0);
        const auto march = horizon_map(engine, m.f, b, m.depth, Algorithm::march, k, 4 * range);
        reference::Options opt;
        opt.borders = b;
        opt.depth = m.depth;
        const reference::PreparedMap map(m.f, opt);
        for (int j = 0; j < k; ++j) {
          const double phi = 2 * std::numbers::pi * j / k;
          const bool axis = (j * 4) % k == 0;
          std::vector<double> vs_march, vs_ref;
          double below_march = 0;
          for (int row = 0; row < m.f.height; ++row)
            for (int col = 0; col < m.f.width; ++col) {
              const std::size_t i = (static_cast<std::size_t>(row) * m.f.width + col) * k + j;
              const double ref = sin_of(reference::horizon_slope(map, col, row, phi));
              vs_march.push_back(std::abs(sweep[i] - march[i]));
              vs_ref.push_back(std::abs(sweep[i] - ref));
              below_march = std::max(below_march, static_cast<double>(march[i] - sweep[i]));
            }
          const Stats sm = stats(vs_march), sr = stats(vs_ref);
          SCOPED_TRACE(std::string(m.name) + (b == Borders::wrap ? " wrap" : " clamp") +
                       " azimuth " + std::to_string(360 * j / k));
          if (axis) {
            EXPECT_LT(sr.max, 1e-5);
            EXPECT_LT(below_march, 1e-5);
          } else {
            EXPECT_LT(sr.rms, 0.05);
            EXPECT_LT(sr.p99, 0.15);
            EXPECT_LT(sm.rms, 0.05);
            EXPECT_LT(sm.p99, 0.15);
          }
          if (j < k / 4 + 1)
            std::printf(
                "%-5s %-5s %3d deg  vs march rms %.1e p99 %.1e max %.1e | vs exact rms %.1e p99 "
                "%.1e max %.1e\n",
                m.name, b == Borders::wrap ? "wrap" : "clamp", 360 * j / k, sm.rms, sm.p99, sm.max,
                sr.rms, sr.p99, sr.max);
        }
      }
}

struct MapError {
  double rms_c = 0, max_c = 0, rms_ao = 0, max_ao = 0;
};

MapError compare_maps(Engine& engine, const HeightField& f, Borders b, double depth, int d) {
  BakeSpec s = spec_for(b, depth);
  s.outputs = {MapKind::shadowed_normal, MapKind::ao};
  s.horizon.directions = d;
  const auto out = engine.bake(f, s);
  reference::Options opt;
  opt.borders = b;
  opt.depth = depth;
  opt.directions = d;
  const auto ref = reference::bake_all(f, opt);
  MapError e;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    double dc2 = 0;
    for (int a = 0; a < 3; ++a)
      dc2 += std::pow(out.maps[0].pixels[3 * i + a] - ref[i].shadowed_normal[a], 2);
    e.rms_c += dc2;
    e.max_c = std::max(e.max_c, std::sqrt(dc2));
    const double dao = out.maps[1].pixels[i] - ref[i].ao;
    e.rms_ao += dao * dao;
    e.max_ao = std::max(e.max_ao, std::abs(dao));
  }
  e.rms_c = std::sqrt(e.rms_c / ref.size());
  e.rms_ao = std::sqrt(e.rms_ao / ref.size());
  return e;
}

// Maps from sweep horizons against the reference at the same D (so only horizons differ):
// the same maps as device_reference_test.cpp. Measured (default sampling: both lines' horizon
// points seen from the texel): rms |dc| 0.9-1.8e-3, max <= 1.7e-2; the 64-step march gives
// 1.1-7.7e-3 on the same maps.
TEST(DeviceSweep, MapsMatchReference) {
  Engine engine;
  struct Map {
    const char* name;
    HeightField f;
    double depth;
  };
  for (const Map& m :
       {Map{"bumps", test::bumps(32, 24), 0.1}, Map{"noise", test::noise(24, 20, 99), 0.02},
        Map{"step", test::step(32, 16), 0.05}})
    for (Borders b : {Borders::wrap, Borders::clamp}) {
      const MapError e = compare_maps(engine, m.f, b, m.depth, 16);
      SCOPED_TRACE(std::string(m.name) + (b == Borders::wrap ? " wrap" : " clamp"));
      EXPECT_LT(e.rms_c, 3e-3);
      EXPECT_LT(e.max_c, 2.5e-2);
      EXPECT_LT(e.rms_ao, 3e-3);
      EXPECT_LT(e.max_ao, 2.5e-2);
      std::printf("%-6s %-5s rms|dc| %.2e max %.2e rms|dao| %.2e max %.2e\n", m.name,
                  b == Borders::wrap ? "wrap" : "clamp", e.rms_c, e.max_c, e.rms_ao, e.max_ao);
    }
}

// Exact cases of METHOD 4 hold through the sweep path too: a flat map gives c = (0,0,1) and
// ao = 1 exactly; a tilted plane with clamp borders gives c = N, to 3e-5: a texel sees the
// horizon points of the lines beside it from its own height, and their offset across the
// azimuth adds a height the along-line distance does not account for (measured 1.1e-5).
TEST(DeviceSweep, FlatAndTiltedPlaneAreExact) {
  Engine engine;
  {
    BakeSpec s = spec_for(Borders::wrap, 0.05);
    s.outputs = {MapKind::shadowed_normal, MapKind::ao};
    const auto out = engine.bake(test::flat(37, 23), s);
    for (std::size_t i = 0; i < out.maps[1].pixels.size(); ++i) {
      ASSERT_EQ(out.maps[0].pixels[3 * i], 0.0f);
      ASSERT_EQ(out.maps[0].pixels[3 * i + 2], 1.0f);
      ASSERT_EQ(out.maps[1].pixels[i], 1.0f);
    }
  }
  {
    BakeSpec s = spec_for(Borders::clamp, 0.05);
    s.outputs = {MapKind::normal, MapKind::shadowed_normal, MapKind::ao};
    const auto out = engine.bake(test::plane(29, 31, 0.2f, 0.01f, -0.02f), s);
    for (std::size_t i = 0; i < out.maps[2].pixels.size(); ++i) {
      for (int a = 0; a < 3; ++a)
        ASSERT_NEAR(out.maps[1].pixels[3 * i + a], out.maps[0].pixels[3 * i + a], 3e-5);
      ASSERT_NEAR(out.maps[2].pixels[i], 1.0f, 3e-5);
    }
  }
}

// Progress reports carry the cost model's ETA (falling to 0 at the end), so a service can show
// one from the first report on.
TEST(DeviceSweep, ProgressCarriesAnEta) {
  Engine engine;
  BakeSpec s = spec_for(Borders::wrap, 0.05);
  std::vector<BakeProgress> seen;
  engine.bake(test::bumps(64, 64), s, [&](const BakeProgress& p) { seen.push_back(p); });
  ASSERT_GE(seen.size(), 3u);
  for (const auto& p : seen) EXPECT_GE(p.eta_seconds, 0.0) << p.stage;
  EXPECT_GT(seen.front().eta_seconds, 0.0);
  EXPECT_DOUBLE_EQ(seen.back().eta_seconds, 0.0);
  const CostEstimate e = engine.estimate(s, plan_bake(s), 64, 64);
  EXPECT_GT(e.seconds, 0.0);
  EXPECT_GT(e.device_bytes, 64u * 64 * 4 * 7);
}

// Chunked and cancellable like the march: canceled from the progress callback once the first
// batch of directions is integrated, the bake stops with Error(canceled) before the next one
// (one batch is in flight behind the one being enqueued) and returns no maps.
TEST(DeviceSweep, CancelStopsTheBake) {
  Engine engine;
  BakeSpec s = spec_for(Borders::wrap, 0.05);
  s.outputs = {MapKind::shadowed_normal, MapKind::ao};
  s.horizon.directions = 64;  // 8 batches of 8, a sweep launch per direction
  test::expect_cancel_within_a_chunk(engine, test::noise(256, 256, 3), s, 1);
}

}  // namespace
}  // namespace hbake
