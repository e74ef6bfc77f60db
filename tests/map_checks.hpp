// What every baked map must satisfy, whatever the input (docs/numerics.md): finite values,
// |c| <= 1, c.N >= 0, 0 <= ao <= 1; and comparisons of maps with stated tolerances.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "bake/engine.hpp"
#include "bake/reference.hpp"

namespace hbake::test {

inline const MapImage* find_map(const std::vector<MapImage>& maps, const std::string& name) {
  for (const auto& m : maps)
    if (m.name == name) return &m;
  return nullptr;
}

// A number for a failure message: 3 significant digits, exponent when small ("2.2e-16").
inline std::string short_number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", v);
  return text;
}

// Rounding slack of the float32 kernels for the vector bounds (ao's bounds hold exactly).
constexpr double kVectorSlack = 2e-6;

// Bounds of the maps a bake returned (any subset of normal, shadowed_normal, ao, bent_normal).
// max_c: the bound on |c|, 1 (METHOD 1) unless the bake adds bounce light (docs/method.md).
inline ::testing::AssertionResult maps_are_sound(const std::vector<MapImage>& maps,
                                                 double max_c = 1.0) {
  for (const auto& m : maps)
    for (std::size_t i = 0; i < m.pixels.size(); ++i)
      if (!std::isfinite(m.pixels[i]))
        return ::testing::AssertionFailure() << m.name << ": non-finite value at " << i;
  const MapImage* n = find_map(maps, "normal");
  const MapImage* c = find_map(maps, "shadowed_normal");
  const MapImage* ao = find_map(maps, "ao");
  const MapImage* bent = find_map(maps, "bent_normal");
  const std::size_t texels = maps.empty() ? 0 : maps[0].pixels.size() / maps[0].channels();
  for (std::size_t i = 0; i < texels; ++i) {
    if (n) {
      const float* v = &n->pixels[3 * i];
      const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      if (std::abs(len - 1.0) > kVectorSlack || !(v[2] > 0.0f))
        return ::testing::AssertionFailure()
               << "normal " << i << ": |N| = " << len << ", N.z = " << v[2];
    }
    if (c) {
      const float* v = &c->pixels[3 * i];
      const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      if (len > max_c + kVectorSlack)
        return ::testing::AssertionFailure() << "shadowed_normal " << i << ": |c| = " << len;
      if (n) {
        const float* nn = &n->pixels[3 * i];
        const double dot = v[0] * nn[0] + v[1] * nn[1] + v[2] * nn[2];
        if (dot < -kVectorSlack)
          return ::testing::AssertionFailure() << "shadowed_normal " << i << ": c.N = " << dot;
      }
    }
    if (ao && !(ao->pixels[i] >= 0.0f && ao->pixels[i] <= 1.0f))
      return ::testing::AssertionFailure() << "ao " << i << " = " << ao->pixels[i];
    if (bent) {
      const float* v = &bent->pixels[3 * i];
      const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      if (std::abs(len - 1.0) > kVectorSlack)
        return ::testing::AssertionFailure() << "bent_normal " << i << ": |b| = " << len;
    }
  }
  return ::testing::AssertionSuccess();
}

struct MapError {
  double max = 0.0;
  double mean = 0.0;
};

inline MapError map_error(const MapImage& a, const std::vector<float>& b) {
  MapError e;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    const double d = std::abs(static_cast<double>(a.pixels[i]) - b[i]);
    e.max = std::max(e.max, d);
    e.mean += d;
  }
  if (!a.pixels.empty()) e.mean /= static_cast<double>(a.pixels.size());
  return e;
}

// The reference's maps as interleaved float images, for map_error.
struct ReferenceImages {
  std::vector<float> normal, c, ao;
};

inline ReferenceImages reference_images(const std::vector<reference::TexelMaps>& ref) {
  ReferenceImages r;
  for (const auto& t : ref) {
    for (int a = 0; a < 3; ++a) {
      r.normal.push_back(static_cast<float>(t.normal[a]));
      r.c.push_back(static_cast<float>(t.shadowed_normal[a]));
    }
    r.ao.push_back(static_cast<float>(t.ao));
  }
  return r;
}

}  // namespace hbake::test
