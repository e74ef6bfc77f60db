// Procedural height maps shared by the bench tools: a hash, tileable value noise, and sampling
// a function of (u, v) in [0,1)^2 at texel centres. Deterministic: same arguments, same map.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/height_field.hpp"

namespace hbake::bench {

inline double hash01(std::uint32_t x, std::uint32_t y, std::uint32_t o) {
  std::uint32_t h = x * 374761393u + y * 668265263u + o * 2246822519u;
  h = (h ^ (h >> 13)) * 1274126177u;
  return static_cast<double>((h ^ (h >> 16)) & 0xffffff) / 0xffffff;
}

// Tileable value noise: `octaves` octaves from `first` cells across, each half the amplitude;
// octave o hashes with seed o + salt.
inline double value_noise(double u, double v, int first, int octaves, std::uint32_t salt = 0) {
  double sum = 0, amp = 1, total = 0;
  for (int o = 0; o < octaves; ++o) {
    const int cells = first << o;
    const double x = u * cells, y = v * cells;
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    const double fx = x - x0, fy = y - y0;
    auto at = [&](int i, int j) {
      return hash01(static_cast<std::uint32_t>(((i % cells) + cells) % cells),
                    static_cast<std::uint32_t>(((j % cells) + cells) % cells),
                    static_cast<std::uint32_t>(o) + salt);
    };
    const double sx = fx * fx * (3 - 2 * fx), sy = fy * fy * (3 - 2 * fy);
    const double a = at(x0, y0) + sx * (at(x0 + 1, y0) - at(x0, y0));
    const double b = at(x0, y0 + 1) + sx * (at(x0 + 1, y0 + 1) - at(x0, y0 + 1));
    sum += amp * (a + sy * (b - a));
    total += amp;
    amp *= 0.5;
  }
  return sum / total;
}

// An n x n map whose texel (c, r) is value((c + 0.5) / n, (r + 0.5) / n).
template <class F>
HeightField sample_map(int n, F&& value) {
  HeightField f;
  f.width = f.height = n;
  f.values.resize(static_cast<std::size_t>(n) * n);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      f.values[static_cast<std::size_t>(r) * n + c] =
          static_cast<float>(value((c + 0.5) / n, (r + 0.5) / n));
  return f;
}

// The accuracy map set (bench/accuracy.cpp, bench/scenes.cpp), defined on the unit square
// (resolution independent, all tileable): smooth bumps, multi-octave noise, sharp cliffs,
// narrow grooves, single spikes. Unknown kinds are flat (0).
inline double accuracy_map_value(const std::string& kind, double u, double v) {
  constexpr double kPi = 3.14159265358979323846;
  if (kind == "bumps")
    return 0.5 + 0.25 * std::sin(2 * kPi * 2 * u) * std::cos(2 * kPi * 3 * v) +
           0.15 * std::cos(2 * kPi * (u + 2 * v));
  if (kind == "noise") return value_noise(u, v, 4, 6);
  if (kind == "cliffs") return std::floor(5.0 * value_noise(u, v, 4, 2)) / 5.0;  // terraces
  if (kind == "grooves") {
    // Narrow V grooves (1/40 of the width) along a few lines, on a gentle slope.
    double depth = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = std::abs(std::remainder(u * (k + 1) + v * (2 - k) + 0.1 * k, 1.0 / 2));
      depth = std::max(depth, std::max(0.0, 1.0 - d * 40.0));
    }
    return 0.6 - 0.5 * depth + 0.05 * std::sin(2 * kPi * u);
  }
  if (kind == "spikes") {
    // Single-texel-wide spikes (a few per map) on flat ground: 1/64 of the width.
    double h = 0.1;
    for (int k = 0; k < 5; ++k) {
      const double cu = hash01(k, 1, 9), cv = hash01(k, 2, 9);
      const double du = std::remainder(u - cu, 1.0), dv = std::remainder(v - cv, 1.0);
      if (std::abs(du) < 0.5 / 64 && std::abs(dv) < 0.5 / 64) h = 1.0;
    }
    return h;
  }
  return 0.0;
}

// Tileable multi-octave value noise with a few sharp ridges: a stand-in for a production map
// (the engine and encoding benchmarks' map).
inline HeightField terrain(int n) {
  HeightField f;
  f.width = f.height = n;
  f.values.resize(static_cast<std::size_t>(n) * n);
  auto hash = [](std::uint32_t x, std::uint32_t y, std::uint32_t o) {
    std::uint32_t h = x * 374761393u + y * 668265263u + o * 2246822519u;
    h = (h ^ (h >> 13)) * 1274126177u;
    return static_cast<double>((h ^ (h >> 16)) & 0xffffff) / 0xffffff;
  };
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      double v = 0, amp = 1, total = 0;
      for (int o = 0; o < 6; ++o) {
        const int cells = 4 << o;
        const double x = static_cast<double>(c) * cells / n, y = static_cast<double>(r) * cells / n;
        const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
        const double fx = x - x0, fy = y - y0;
        auto at = [&](int i, int j) {
          return hash(static_cast<std::uint32_t>(i % cells), static_cast<std::uint32_t>(j % cells),
                      static_cast<std::uint32_t>(o));
        };
        const double sx = fx * fx * (3 - 2 * fx), sy = fy * fy * (3 - 2 * fy);
        const double a = at(x0, y0) + sx * (at(x0 + 1, y0) - at(x0, y0));
        const double b = at(x0, y0 + 1) + sx * (at(x0 + 1, y0 + 1) - at(x0, y0 + 1));
        const double octave = a + sy * (b - a);
        v += amp * (o == 2 ? 1.0 - std::abs(2 * octave - 1) : octave);  // one ridged octave
        total += amp;
        amp *= 0.5;
      }
      f.values[static_cast<std::size_t>(r) * n + c] = static_cast<float>(v / total);
    }
  return f;
}

}  // namespace hbake::bench
