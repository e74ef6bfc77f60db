// Height maps for tests, generated (fixed seeds), plus small helpers to compare maps.
#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include "common/height_field.hpp"

namespace hbake::test {

inline HeightField make_field(int w, int h, auto&& fn) {
  HeightField f;
  f.width = w;
  f.height = h;
  f.values.resize(static_cast<std::size_t>(w) * h);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) f.values[static_cast<std::size_t>(r) * w + c] = fn(c, r);
  return f;
}

inline HeightField flat(int w, int h, float v = 0.5f) {
  return make_field(w, h, [v](int, int) { return v; });
}

// h = h0 + gx * col + gy * row: a plane (not tileable; use with clamp).
inline HeightField plane(int w, int h, float h0, float gx, float gy) {
  return make_field(w, h, [=](int c, int r) { return h0 + gx * c + gy * r; });
}

// Smooth periodic bumps: tiles seamlessly.
inline HeightField bumps(int w, int h, int fx = 2, int fy = 3) {
  return make_field(w, h, [=](int c, int r) {
    const double x = 2 * std::numbers::pi * c / w, y = 2 * std::numbers::pi * r / h;
    return static_cast<float>(0.5 + 0.25 * std::sin(fx * x) * std::cos(fy * y) +
                              0.15 * std::cos(x + 2 * y));
  });
}

// White noise in [0,1] with a fixed seed: the hardest case for sampling.
inline HeightField noise(int w, int h, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  HeightField f = flat(w, h);
  for (float& v : f.values) v = u(rng);
  return f;
}

// A step: 0 on the left half, 1 on the right.
inline HeightField step(int w, int h) {
  return make_field(w, h, [w](int c, int) { return c < w / 2 ? 0.0f : 1.0f; });
}

}  // namespace hbake::test
