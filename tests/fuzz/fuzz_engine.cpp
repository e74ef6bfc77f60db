// libFuzzer target: the engine on tiny random maps and random specs. The first bytes choose
// the size (1..8 x 1..8), borders, depth (1e-6 .. 1e3), directions and steps; the rest are
// height samples (bytes -> [0,1], or raw floats, NaN/Inf included). A bake either throws
// hbake::Error (NaN/Inf and overflowing heights: non_finite / invalid_image) or returns maps
// that pass map_checks.hpp's bounds: finite, |c| <= 1, c.N >= 0, 0 <= ao <= 1.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "bake/engine.hpp"
#include "common/error.hpp"
#include "map_checks.hpp"

namespace {

struct Bytes {
  const std::uint8_t* p;
  std::size_t n;
  std::uint8_t next() {
    if (n == 0) return 0;
    --n;
    return *p++;
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static std::unique_ptr<hbake::Engine> engine = std::make_unique<hbake::Engine>();
  Bytes in{data, size};
  const int w = 1 + in.next() % 8, h = 1 + in.next() % 8;
  const std::uint8_t mode = in.next();
  nlohmann::json spec_json = {
      {"outputs", {"normal", "shadowed_normal", "ao", "bent_normal", "curvature"}},
      {"borders", mode & 1 ? "clamp" : "wrap"},
      {"depth", std::pow(10.0, -6.0 + 9.0 * in.next() / 255.0)},
      {"quality", "custom"},
      {"bent_normal", {{"weighting", mode & 2 ? "uniform" : "cosine"}}},
      // D >= 4: one to three slices cannot represent the hemisphere (|c| reached 1.13 at
      // D = 1; docs/numerics.md, open items).
      {"horizon", {{"directions", 4 + in.next() % 40}, {"steps", 1 + in.next() % 80}}}};
  if (mode & 4) spec_json["horizon"]["max_distance"] = 0.01 + in.next() / 64.0;
  if (mode & 16)  // interreflection (METHOD 7): 1-4 bounces of any albedo into c and ao
    spec_json["scene"] = {
        {"lights", {{{"type", "directional"}, {"elevation", {0, 90}}}}},
        {"interreflection",
         {{"bounces", 1 + (mode >> 5) % 4}, {"albedo", in.next() / 255.0}, {"ao", true}}}};
  const hbake::BakeSpec spec = hbake::parse_spec(spec_json);

  hbake::HeightField f;
  f.width = w;
  f.height = h;
  for (int i = 0; i < w * h; ++i) {
    if (mode & 8) {  // raw float bits: NaN, Inf, denormals, huge values
      std::uint32_t bits = 0;
      for (int b = 0; b < 4; ++b) bits = bits << 8 | in.next();
      float v;
      std::memcpy(&v, &bits, 4);
      f.values.push_back(v);
    } else {
      f.values.push_back(in.next() / 255.0f);
    }
  }
  try {
    const hbake::BakeOutput out = engine->bake(f, spec);
    // Each bounce adds at most (1 - ao) |c| of the last: |c| <= 1 + bounces.
    const int bounces =
        spec.scene && spec.scene->interreflection ? spec.scene->interreflection->bounces : 0;
    const auto sound = hbake::test::maps_are_sound(out.maps, 1.0 + bounces);
    if (!sound) {
      std::fprintf(stderr, "unsound maps: %s\ninput:", sound.message());
      for (std::size_t i = 0; i < size; ++i) std::fprintf(stderr, " %02x", data[i]);
      std::fprintf(stderr, "\n");
      std::abort();
    }
  } catch (const hbake::Error& e) {
    if (e.code() != hbake::ErrorCode::non_finite && e.code() != hbake::ErrorCode::invalid_image)
      std::abort();
  }
  return 0;
}
