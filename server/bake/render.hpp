// Lit renders of baked maps (METHOD 5's table): for a distant unit light L (tangent space, +y up
// the image), the diffuse shading each method's stored maps give, and the ground truth from
// exact reference horizons at L's azimuth. CPU code over MapImages; the comparison report
// (bench/) and the job preview use the same functions. Maps must be in the +Y frame
// (normal_y "+Y", signed encoding): the engine's MapImages are, before any file encoding.
#pragma once

#include <array>
#include <optional>
#include <string_view>
#include <vector>

#include "bake/reference.hpp"
#include "common/height_field.hpp"

namespace hbake::render {

using Vec3 = reference::Vec3;

enum class Method { ground_truth, classic_normal, bent_normal, rnm, shadowed_normal };
const char* method_name(Method m);  // "ground_truth", "normal", "bent_normal", "rnm", ...
std::optional<Method> method_from_name(std::string_view name);  // the inverse; nullopt: no such

// L from elevation above the tangent plane and azimuth (counter-clockwise from +x), radians.
Vec3 light_direction(double elevation, double azimuth);

// The maps a method reads (METHOD 5): classic normal: normal; bent normals: bent_normal
// (uniform weighting) and ao; rnm: rnm; shadowed normal: shadowed_normal. Missing ones throw.
struct MethodMaps {
  const MapImage* normal = nullptr;
  const MapImage* shadowed_normal = nullptr;
  const MapImage* ao = nullptr;
  const MapImage* bent_normal = nullptr;
  const MapImage* rnm = nullptr;
};

// Per texel (row-major): classic max(0, L.N); bent ao max(0, L.B); rnm sum_i w_i max(0, L.b_i);
// shadowed normal max(0, L.c). Not ground_truth (it needs the height field).
std::vector<float> shade(Method m, const MethodMaps& maps, const Vec3& light);

// Ground truth V(L) max(0, L.N): N and the exact horizon at L's azimuth from the CPU reference
// (double precision, exact horizons on the bilinear surface); V = 1 iff L's elevation is above
// the horizon. Texels in row-major order.
std::vector<float> ground_truth(const reference::PreparedMap& map, const Vec3& light);

// The same for one texel (for tests against a Monte-Carlo shadow ray).
double ground_truth_texel(const reference::PreparedMap& map, int col, int row, const Vec3& light);

// Response to a uniform sky over the upper hemisphere, (1/pi) int_{z>0} shade(L) dL, in closed
// form per method: classic (1 + N_z)/2; bent ao (1 + B_z)/2; rnm (1 + 1/sqrt 3)/2 sum w_i;
// shadowed normal (|c| + c_z)/2. The truth is ao (cosine-weighted visibility).
std::vector<float> uniform_sky(Method m, const MethodMaps& maps);

}  // namespace hbake::render
