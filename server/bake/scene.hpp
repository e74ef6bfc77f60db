// Scenes (METHOD 9): the lights a map will be lit by, from spec "scene", and what follows from
// them for a bake: the light domain, its least-squares projection (the 3x3 system M and the
// per-azimuth elevation bands the slice integration weighs), and the bound on how far a
// horizon search must look. Angles in the spec are degrees in the tangent frame (elevation
// above the surface plane, azimuth counter-clockwise from +x); here they are radians.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace hbake {

struct DirectionalLight {
  double elevation0 = 0, elevation1 = 0;  // radians, 0 <= e0 <= e1 <= pi/2
  // Counter-clockwise from azimuth0 to azimuth1 (radians in [0, 2 pi)); full: every azimuth.
  double azimuth0 = 0, azimuth1 = 0;
  bool full_azimuth = false;
  double weight = 1.0;
  double sun_radius = 0.0;  // radians; a fixed light's disk (default 0.27 degrees)
  // A single direction (both intervals collapsed): a fixed light, not part of the domain.
  bool fixed() const { return elevation0 == elevation1 && !full_azimuth && azimuth0 == azimuth1; }
  // Angular width of the azimuth interval (2 pi when full).
  double azimuth_span() const;
  bool contains_azimuth(double phi) const;
};

// METHOD 7: light bounced between texels, folded into shadowed_normal (and into ao when `ao`).
struct Interreflection {
  int bounces = 1;
  double albedo = 0.5;      // every texel's, unless albedo_map
  bool albedo_map = false;  // spec "albedo": "map": the job's albedo image (one per texel)
  bool ao = false;          // ao becomes the irradiance under a uniform sky with the bounces
};

struct Scene {
  std::vector<DirectionalLight> lights;  // ranges and fixed lights, as listed
  std::optional<double> sky;             // a sky light's weight
  std::optional<Interreflection> interreflection;
  double epsilon = 0.01;  // weight of the hemisphere outside the domain (METHOD 9)

  // Highest weight outside every range: epsilon, or the sky's weight when it is higher.
  double base_weight() const { return sky ? std::max(epsilon, *sky) : epsilon; }
  bool has_ranges() const;
  // The fixed lights, in the order listed (the shadow map's channels).
  std::vector<const DirectionalLight*> fixed_lights() const;
  // The lowest elevation of any directional light (a range's lowest, a fixed light's disk's
  // lowest edge); pi/2 with none.
  double min_elevation() const;
  // True when the ranges cover the whole hemisphere with one weight and there is no other
  // weight: the projection is then the seed's (METHOD 9: no scene = the upper hemisphere).
  bool whole_hemisphere() const;
};

// Parses spec "scene" (`field` = "scene"); errors name the field ("scene.lights[1].elevation").
Scene parse_scene(const nlohmann::json& j, const std::string& field);
// Normalised form, degrees, every field explicit (intervals as [lo, hi], fixed as a number).
nlohmann::json scene_to_json(const Scene& scene);
// The JSON Schema of what parse_scene accepts, from its own ranges (part of spec_schema()).
nlohmann::json scene_schema();

// The scene-aware projection of one bake (METHOD 9), for D integration azimuths
// phi_k = 2 pi (k + 1/2) / D. With w(L) = max(base, weights of the ranges containing L):
//   M = base (2 pi / 3) I + W,  W = sum over the domain's boxes (w - base) int L L^T dL,
//   c = N - A (N - c_seed) - C O,  A = base (2 pi / 3) M^-1,  C = (2 pi / D) M^-1,
// where O = sum_k sum_bands weight * int (omega.N) omega cos(theta) dtheta over each band's
// elevations cut to the occluded interval [theta_N, theta_h] (integrate.cl, HB_ACC_C_SCENE).
// An unoccluded texel has c_seed = N and O = 0, so c = N exactly.
struct SceneBand {
  double elevation0, elevation1;  // radians
  double weight;                  // (w - base) x the fraction of the slice's width it covers
};
struct SceneProjection {
  std::array<double, 9> m{};                  // M, row-major
  std::array<double, 9> a{};                  // A
  std::array<double, 9> c{};                  // C
  std::vector<std::vector<SceneBand>> bands;  // per azimuth k, ascending, weight > 0
};
// Throws Error(invalid_spec, field "scene") when M is singular (a domain without extent and
// no weight outside it).
SceneProjection scene_projection(const Scene& scene, int directions);

// The fraction of a sun's disk (centre at `elevation`, angular radius `radius`, radians) above a
// horizon at `horizon` elevation, the horizon taken as level across the disk; radius 0: 1 when
// the centre is above it, else 0.
double disk_visible_fraction(double elevation, double radius, double horizon);

// The most bands any azimuth can have (kernels: HB_SCENE_BANDS slots per direction).
int max_scene_bands();

}  // namespace hbake
