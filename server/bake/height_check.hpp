// Validation of a height field before any bake (METHOD 8, docs/numerics.md): every path that
// bakes (hbaked bake, the service, the tests) goes through Engine::bake, which calls this once.
#pragma once

#include "bake/spec.hpp"
#include "common/height_field.hpp"

namespace hbake {

// Largest |h * depth * width| (texel units) the float32 kernels take: differences of two such
// heights, their squares (normals) and their slopes over sub-texel steps stay finite.
inline constexpr double kMaxTexelHeight = 1e18;

// Throws Error(invalid_image) for an empty or inconsistent field, Error(non_finite) naming the
// first NaN or Inf texel as "(x, y)", and Error(invalid_image) naming the first texel whose
// height in texel units is over kMaxTexelHeight (with the depth and width that made it so).
void check_heights(const HeightField& field, double depth);

// The albedo image of a bake (METHOD 7, scene.interreflection.albedo "map"), or nullptr: it is
// required exactly when the spec says "map"; it has the height map's size; every value is
// finite and in [0, 1] (integer images arrive normalised). Throws Error(invalid_spec) naming
// scene.interreflection.albedo, or Error(invalid_image) naming the field "albedo" and the texel.
void check_albedo(const HeightField& heights, const HeightField* albedo, const BakeSpec& spec);

}  // namespace hbake
