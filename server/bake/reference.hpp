// CPU reference of METHOD.md sections 1-4 and 6, in double precision. Deliberately simple and
// sharing no code with the OpenCL kernels: the kernels are tested against it, and it is tested
// against the exact cases of METHOD 4 and against the Monte-Carlo ray caster (monte_carlo.hpp).
//
// Conventions (METHOD 2): texel (col,row) centre sits at tangent-space (x,y) = (col, -row);
// +x = increasing column, +y = up the image (decreasing row), +z out of the surface.
// Heights in texel units: H = h * depth * width. The surface is the bilinear interpolation of
// the samples. Azimuth phi: direction (cos phi, sin phi) in the tangent plane, i.e. a step of
// (+cos phi) columns and (-sin phi) rows.
#pragma once

#include <array>
#include <optional>
#include <vector>

#include "bake/scene.hpp"
#include "common/height_field.hpp"

namespace hbake::reference {

using Vec3 = std::array<double, 3>;

// How the D-point sum over azimuths turns slice integrals into maps (docs/numerics.md).
// subtractive: METHOD 4 literally, X = X0 - k sum(occluded). consistent (the kernels' form): the
// whole hemisphere is integrated by the same sum, and its quadrature error is shared out in
// proportion to the occluded fraction, X = X0 - k Q + w (k F - X0); unoccluded texels still give
// exactly N / 1, fully occluded ones exactly 0, and 0 <= ao <= 1, c.N >= 0 hold for any D. Both
// converge to the same integral as D grows.
enum class SliceQuadrature { subtractive, consistent };

struct Options {
  Borders borders = Borders::wrap;
  double depth = 0.05;  // height 1.0 = depth * width texels
  int directions = 1024;
  // Search radius in texels; nullopt = unlimited (clamp: to the border; wrap: until the exact
  // early-exit bound proves no farther sample can rise above the horizon).
  std::optional<double> max_distance;
  SliceQuadrature quadrature = SliceQuadrature::consistent;
};

// Heights of the whole map in texel units (h * depth * width), row-major.
std::vector<double> texel_heights(const HeightField& field, double depth);

// Unit normal from central differences of H (METHOD 2). clamp: one-sided at the border;
// a map one texel wide (or high) has zero slope along that axis. wrap: modulo the size.
Vec3 normal_at(const HeightField& field, const Options& options, int col, int row);

// Exact horizon slope tan(theta_h) at texel (col,row) toward azimuth phi: the supremum over
// 0 < t <= R of (H(p + t d) - H(p)) / t on the bilinear surface, found by walking the cells the
// ray crosses and maximising the slope analytically on each segment (H is quadratic in t there).
// Returns -infinity when there is no sample (clamp, pointing out of the map at the border).
// With wrap and unlimited range the result is >= 0 (METHOD 3).
double horizon_slope(const HeightField& field, const Options& options, int col, int row,
                     double phi);

// horizon_slope at the D = options.directions azimuths phi_k = 2 pi (k + 1/2) / D, k = 0..D-1,
// sharing one preparation of the map (prefer it to D calls of horizon_slope).
std::vector<double> horizon_slopes(const HeightField& field, const Options& options, int col,
                                   int row);

struct TexelMaps {
  Vec3 normal;
  Vec3 shadowed_normal;  // c, equation (1)
  double ao = 1.0;
  Vec3 bent_cosine;   // normalize(c)
  Vec3 bent_uniform;  // normalize(integral of V omega)
  // Radiosity normal map weights in Valve's basis (METHOD 5): self-shadowed
  // w_i = max(0, N.b_i) * (visible part of the lobe max(0, omega.b_i) over z > 0) / (whole lobe),
  // and the classic unshadowed max(0, N.b_i).
  Vec3 rnm{};
  Vec3 rnm_classic{};
};

// Valve's basis b_0, b_1, b_2 (Source SDK bumpvects.h), tangent frame (+y up the image).
const std::array<Vec3, 3>& rnm_basis();

// The classic (unshadowed) RNM weights max(0, N.b_i).
Vec3 rnm_classic(const Vec3& normal);

// The exact integral of max(0, omega.b_i) over the upper hemisphere z > 0: pi (1 + b_z) / 2
// (the same for the three basis vectors, b_z = 1/sqrt 3).
double rnm_lobe_integral();

// Closed-form slice integration (METHOD 4, subtractive form) for a texel with normal N and
// horizon slopes tan(theta_h) at azimuths phi_k = 2 pi (k + 1/2) / D, k = 0..D-1.
TexelMaps integrate_slices(const Vec3& normal, const std::vector<double>& horizon_slopes,
                           SliceQuadrature quadrature = SliceQuadrature::consistent);

// The scene-aware shadowed normal (METHOD 9, scene.hpp SceneProjection for the same D as the
// slopes): c = N - A (N - c_seed) - C O, O summing over the azimuths and each azimuth's bands
// the integral of (omega.N) omega cos(theta) over the band cut to the occluded interval
// [theta_N, max(theta_N, theta_h)], times the band's weight.
Vec3 scene_fit(const Vec3& normal, const Vec3& c_seed, const std::vector<double>& horizon_slopes,
               const SceneProjection& projection);

// All maps at one texel: normal, exact horizons for D azimuths, integrate_slices.
TexelMaps bake_texel(const HeightField& field, const Options& options, int col, int row);

// Every texel; texels in row-major order.
std::vector<TexelMaps> bake_all(const HeightField& field, const Options& options);

// The map prepared once for many queries: heights in texel units, the highest sample and the
// options, all validated (throws hbake::Error: non_finite for NaN/Inf heights, invalid_spec for a
// non-finite depth or a NaN max_distance). Each function above that takes a HeightField prepares
// the map again, O(W*H) per call; loops over texels should prepare once and use the overloads.
class PreparedMap {
 public:
  PreparedMap(const HeightField& field, const Options& options);

  const Options& options() const { return options_; }
  int width() const { return width_; }
  int height() const { return height_; }
  double highest() const { return highest_; }
  // Height at integer (col,row) with the border rule: wrap modulo the size, clamp to the edge.
  double at(long long col, long long row) const;

 private:
  Options options_;
  int width_ = 0;
  int height_ = 0;
  std::vector<double> heights_;
  double highest_ = 0.0;
};

Vec3 normal_at(const PreparedMap& map, int col, int row);
double horizon_slope(const PreparedMap& map, int col, int row, double phi);

// The exact horizon toward phi and the point that makes it: tan(theta_h) as horizon_slope, and
// the distance t (texels) along (cos phi, sin phi) of the surface point q = p + t d whose slope
// it is (0 where the horizon is the tangent at p itself, or the start value 0 of wrap).
struct HorizonPoint {
  double slope = 0.0;
  double distance = 0.0;
};
HorizonPoint horizon_point(const PreparedMap& map, int col, int row, double phi);

// A of METHOD 4 for one azimuth: the cosine-weighted solid angle of the occluded interval
// [theta_N, max(theta_N, theta_h)], the integral of (omega.N) cos(theta) d theta over it.
double occluded_cosine(const Vec3& normal, double slope, double phi);

// METHOD 7, `bounces` bounces of interreflection for every texel (row-major), at the options'
// D azimuths from the exact horizons:
//   c <- c0 + sum_k A_k rho(q_k) c(q_k) / sum_k W_k,   ao likewise with ao(q_k),
// A_k = occluded_cosine, W_k the same over the slice's whole front half (the consistent
// quadrature; in the limit sum W_k dphi = pi), q_k the point the slice's middle occluded
// direction (elevation (theta_N + max(theta_N, theta_h)) / 2) meets (docs/method.md,
// "Interreflection"), c(q), ao(q), rho(q) bilinear with the border rule. c: the bounce-0 shadowed
// normals (tangent frame, +y up), replaced; ao: the same for ao, or nullptr. albedo: one value per
// texel, or one value for all.
void add_bounces(const PreparedMap& map, int bounces, const std::vector<double>& albedo,
                 std::vector<Vec3>& c, std::vector<double>* ao);
std::vector<double> horizon_slopes(const PreparedMap& map, int col, int row);
TexelMaps bake_texel(const PreparedMap& map, int col, int row);

}  // namespace hbake::reference
