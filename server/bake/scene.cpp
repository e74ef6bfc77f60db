#include "bake/scene.hpp"

#include <algorithm>
#include <cmath>

#include "common/error.hpp"

namespace hbake {
namespace {

using nlohmann::json;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegree = kPi / 180.0;
constexpr int kMaxRanges = 4;  // a range adds at most two elevation bands (HB_SCENE_BANDS)
constexpr int kMaxLights = 16;
// Ranges the parser checks and scene_schema() publishes (degrees where angles).
constexpr double kElevation[2] = {0.0, 90.0};
constexpr double kAzimuth[2] = {-360.0, 360.0};
constexpr double kWeight[2] = {0.0, 1e3};  // exclusive at 0
constexpr double kSunRadius[2] = {0.0, 10.0};
constexpr double kDefaultSunRadius = 0.27;
constexpr double kEpsilon[2] = {0.0, 1.0};
constexpr int kBounces[2] = {0, 4};

[[noreturn]] void fail(const std::string& field, const std::string& message) {
  throw Error(ErrorCode::invalid_spec, field + ": " + message, field);
}

double number(const json& v, const std::string& field, double lo, double hi) {
  if (!v.is_number()) fail(field, "must be a number");
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi)
    fail(field, "must be in [" + json(lo).dump() + ", " + json(hi).dump() + "], got " + v.dump());
  return x;
}

// A number, or [lo, hi] with lo <= hi unless `wraps`.
std::pair<double, double> interval(const json& v, const std::string& field, double lo, double hi,
                                   bool wraps) {
  if (v.is_number()) {
    const double x = number(v, field, lo, hi);
    return {x, x};
  }
  if (!v.is_array() || v.size() != 2)
    fail(field, "must be a number (a fixed light) or [from, to] in degrees");
  const double a = number(v[0], field + "[0]", lo, hi), b = number(v[1], field + "[1]", lo, hi);
  if (!wraps && a > b) fail(field, "[from, to] needs from <= to, got " + v.dump());
  return {a, b};
}

void reject_unknown(const json& o, const std::string& field, const std::vector<std::string>& ok) {
  for (const auto& [key, value] : o.items())
    if (std::find(ok.begin(), ok.end(), key) == ok.end()) {
      std::string allowed;
      for (const auto& k : ok) allowed += (allowed.empty() ? "" : ", ") + k;
      fail(field + "." + (key.empty() ? "\"\"" : key), "unknown key (allowed: " + allowed + ")");
    }
}

double wrap_angle(double a) {
  a = std::fmod(a, 2 * kPi);
  return a < 0 ? a + 2 * kPi : a;
}

DirectionalLight parse_directional(const json& l, const std::string& field) {
  reject_unknown(l, field, {"type", "elevation", "azimuth", "weight", "sun_radius"});
  DirectionalLight d;
  if (!l.contains("elevation")) fail(field + ".elevation", "is required (degrees, or [from, to])");
  const auto [e0, e1] =
      interval(l["elevation"], field + ".elevation", kElevation[0], kElevation[1], false);
  d.elevation0 = e0 * kDegree;
  d.elevation1 = e1 * kDegree;
  if (!l.contains("azimuth")) {
    d.full_azimuth = true;
  } else {
    const auto [a0, a1] =
        interval(l["azimuth"], field + ".azimuth", kAzimuth[0], kAzimuth[1], true);
    const double span = a1 >= a0 ? a1 - a0 : a1 - a0 + 360.0;
    if (span >= 360.0) {
      d.full_azimuth = true;
    } else {
      d.azimuth0 = wrap_angle(a0 * kDegree);
      d.azimuth1 = span == 0.0 ? d.azimuth0 : wrap_angle(a1 * kDegree);
    }
  }
  if (l.contains("weight"))
    d.weight = number(l["weight"], field + ".weight", kWeight[0], kWeight[1]);
  if (d.weight <= 0.0) fail(field + ".weight", "must be > 0");
  d.sun_radius = kDefaultSunRadius * kDegree;
  if (l.contains("sun_radius"))
    d.sun_radius =
        number(l["sun_radius"], field + ".sun_radius", kSunRadius[0], kSunRadius[1]) * kDegree;
  return d;
}

// int over [t0, t1] x [p0, p1] of L L^T cos(theta) dtheta dphi, row-major.
std::array<double, 9> box_moments(double t0, double t1, double p0, double p1) {
  const double s0 = std::sin(t0), s1 = std::sin(t1), c0 = std::cos(t0), c1 = std::cos(t1);
  const double cos3 = (s1 - s1 * s1 * s1 / 3) - (s0 - s0 * s0 * s0 / 3);  // int cos^3
  const double sin_cos2 = (c0 * c0 * c0 - c1 * c1 * c1) / 3;              // int sin cos^2
  const double sin2_cos = (s1 * s1 * s1 - s0 * s0 * s0) / 3;              // int sin^2 cos
  const double dp = p1 - p0;
  const double s2 = (std::sin(2 * p1) - std::sin(2 * p0)) / 4;
  const double cc = dp / 2 + s2, ss = dp / 2 - s2;
  const double cs = (std::sin(p1) * std::sin(p1) - std::sin(p0) * std::sin(p0)) / 2;
  const double c = std::sin(p1) - std::sin(p0), s = std::cos(p0) - std::cos(p1);
  const double xx = cos3 * cc, yy = cos3 * ss, xy = cos3 * cs;
  const double xz = sin_cos2 * c, yz = sin_cos2 * s, zz = sin2_cos * dp;
  return {xx, xy, xz, xy, yy, yz, xz, yz, zz};
}

// Inverse of a symmetric positive 3x3 (row-major); false when it is singular.
bool invert3(const std::array<double, 9>& m, std::array<double, 9>& inv) {
  const double c00 = m[4] * m[8] - m[5] * m[7], c01 = m[5] * m[6] - m[3] * m[8],
               c02 = m[3] * m[7] - m[4] * m[6];
  const double det = m[0] * c00 + m[1] * c01 + m[2] * c02;
  double scale = 0;
  for (double v : m) scale = std::max(scale, std::abs(v));
  if (!(std::abs(det) > 1e-12 * scale * scale * scale)) return false;
  inv = {c00 / det, (m[2] * m[7] - m[1] * m[8]) / det, (m[1] * m[5] - m[2] * m[4]) / det,
         c01 / det, (m[0] * m[8] - m[2] * m[6]) / det, (m[2] * m[3] - m[0] * m[5]) / det,
         c02 / det, (m[1] * m[6] - m[0] * m[7]) / det, (m[0] * m[4] - m[1] * m[3]) / det};
  return true;
}

}  // namespace

double DirectionalLight::azimuth_span() const {
  if (full_azimuth) return 2 * kPi;
  return azimuth1 >= azimuth0 ? azimuth1 - azimuth0 : azimuth1 - azimuth0 + 2 * kPi;
}

bool DirectionalLight::contains_azimuth(double phi) const {
  if (full_azimuth) return true;
  const double from = wrap_angle(phi - azimuth0);
  return from <= azimuth_span();
}

bool Scene::has_ranges() const {
  return std::any_of(lights.begin(), lights.end(), [](const auto& l) { return !l.fixed(); });
}

double Scene::min_elevation() const {
  double e = kPi / 2;
  for (const auto& l : lights)
    e = std::min(e, l.fixed() ? std::max(0.0, l.elevation0 - l.sun_radius) : l.elevation0);
  return e;
}

std::vector<const DirectionalLight*> Scene::fixed_lights() const {
  std::vector<const DirectionalLight*> out;
  for (const auto& l : lights)
    if (l.fixed()) out.push_back(&l);
  return out;
}

double disk_visible_fraction(double elevation, double radius, double horizon) {
  if (!(radius > 0)) return elevation > horizon ? 1.0 : 0.0;
  // The part of the unit disk above y = -d, d = (elevation - horizon) / radius: the segment area
  // acos(-d) + d sqrt(1 - d^2) over pi.
  const double d = std::clamp((elevation - horizon) / radius, -1.0, 1.0);
  return std::clamp((std::acos(-d) + d * std::sqrt(1.0 - d * d)) / kPi, 0.0, 1.0);
}

bool Scene::whole_hemisphere() const {
  double top = 0;
  for (const auto& l : lights)
    if (!l.fixed()) top = std::max(top, l.weight);
  if (top < base_weight()) return false;
  return std::any_of(lights.begin(), lights.end(), [&](const auto& l) {
    return l.full_azimuth && l.elevation0 == 0.0 && l.elevation1 == kPi / 2 && l.weight == top;
  });
}

Scene parse_scene(const json& j, const std::string& field) {
  if (!j.is_object()) fail(field, "must be an object");
  reject_unknown(j, field, {"lights", "interreflection", "epsilon"});
  Scene scene;
  if (!j.contains("lights") || !j["lights"].is_array() || j["lights"].empty())
    fail(field + ".lights", "must be a non-empty array of lights");
  const json& lights = j["lights"];
  if (lights.size() > kMaxLights)
    fail(field + ".lights", "at most " + std::to_string(kMaxLights) + " lights");
  int ranges = 0;
  for (std::size_t i = 0; i < lights.size(); ++i) {
    const std::string f = field + ".lights[" + std::to_string(i) + "]";
    const json& l = lights[i];
    if (!l.is_object()) fail(f, "must be an object");
    if (!l.contains("type") || !l["type"].is_string())
      fail(f + ".type", "is required: \"directional\" or \"sky\"");
    const std::string type = l["type"];
    if (type == "sky") {
      reject_unknown(l, f, {"type", "weight"});
      if (scene.sky) fail(f, "only one sky light");
      scene.sky =
          l.contains("weight") ? number(l["weight"], f + ".weight", kWeight[0], kWeight[1]) : 1.0;
      if (*scene.sky <= 0.0) fail(f + ".weight", "must be > 0");
    } else if (type == "directional") {
      scene.lights.push_back(parse_directional(l, f));
      if (!scene.lights.back().fixed() && ++ranges > kMaxRanges)
        fail(f, "at most " + std::to_string(kMaxRanges) +
                    " directional ranges (fixed lights are not limited this way)");
    } else {
      fail(f + ".type", "'" + type + "' is not one of directional, sky");
    }
  }
  if (j.contains("epsilon"))
    scene.epsilon = number(j["epsilon"], field + ".epsilon", kEpsilon[0], kEpsilon[1]);
  if (j.contains("interreflection")) {
    const json& r = j["interreflection"];
    const std::string f = field + ".interreflection";
    if (!r.is_object()) fail(f, "must be an object");
    reject_unknown(r, f, {"bounces", "albedo", "ao"});
    Interreflection ir;
    if (r.contains("bounces")) {
      if (!r["bounces"].is_number_integer()) fail(f + ".bounces", "must be an integer");
      const auto b = r["bounces"].get<long long>();
      if (b < kBounces[0] || b > kBounces[1])
        fail(f + ".bounces", "must be in [" + std::to_string(kBounces[0]) + ", " +
                                 std::to_string(kBounces[1]) + "], got " + std::to_string(b));
      ir.bounces = static_cast<int>(b);
    }
    if (r.contains("albedo")) {
      if (r["albedo"].is_string()) {
        if (r["albedo"].get<std::string>() != "map")
          fail(f + ".albedo", "must be a number in [0, 1] or \"map\" (the job's albedo image)");
        ir.albedo_map = true;
      } else {
        ir.albedo = number(r["albedo"], f + ".albedo", 0.0, 1.0);
      }
    }
    if (r.contains("ao")) {
      if (!r["ao"].is_boolean()) fail(f + ".ao", "must be true or false");
      ir.ao = r["ao"].get<bool>();
    }
    scene.interreflection = ir;
  }
  return scene;
}

json scene_to_json(const Scene& scene) {
  auto deg = [](double r) { return std::round(r / kDegree * 1e9) / 1e9; };
  json lights = json::array();
  for (const auto& l : scene.lights) {
    json o = {{"type", "directional"}};
    o["elevation"] = l.elevation0 == l.elevation1
                         ? json(deg(l.elevation0))
                         : json::array({deg(l.elevation0), deg(l.elevation1)});
    if (l.full_azimuth)
      o["azimuth"] = json::array({0, 360});
    else if (l.azimuth0 == l.azimuth1)
      o["azimuth"] = deg(l.azimuth0);
    else
      o["azimuth"] = json::array({deg(l.azimuth0), deg(l.azimuth1)});
    o["weight"] = l.weight;
    o["sun_radius"] = deg(l.sun_radius);
    lights.push_back(o);
  }
  if (scene.sky) lights.push_back({{"type", "sky"}, {"weight", *scene.sky}});
  json out = {{"lights", lights}, {"epsilon", scene.epsilon}};
  if (scene.interreflection)
    out["interreflection"] = {
        {"bounces", scene.interreflection->bounces},
        {"albedo",
         scene.interreflection->albedo_map ? json("map") : json(scene.interreflection->albedo)},
        {"ao", scene.interreflection->ao}};
  return out;
}

int max_scene_bands() {
  return 2 * kMaxRanges - 1;
}

SceneProjection scene_projection(const Scene& scene, int directions) {
  std::vector<const DirectionalLight*> ranges;
  for (const auto& l : scene.lights)
    if (!l.fixed()) ranges.push_back(&l);
  const double base = scene.base_weight();

  // The circle cut at every range's azimuth edges, the elevations at every range's edges: on
  // each cell the weight is constant, max(base, weights of the ranges covering it).
  std::vector<double> cuts = {0.0, 2 * kPi};
  std::vector<double> levels;
  for (const auto* r : ranges) {
    if (!r->full_azimuth) {
      cuts.push_back(r->azimuth0);
      cuts.push_back(r->azimuth1);
    }
    levels.push_back(r->elevation0);
    levels.push_back(r->elevation1);
  }
  std::sort(cuts.begin(), cuts.end());
  cuts.erase(std::unique(cuts.begin(), cuts.end()), cuts.end());
  std::sort(levels.begin(), levels.end());
  levels.erase(std::unique(levels.begin(), levels.end()), levels.end());
  const int spans = static_cast<int>(cuts.size()) - 1;
  const int bands = std::max(0, static_cast<int>(levels.size()) - 1);
  // extra[s][b]: weight above base on azimuth span s, elevation band b.
  std::vector<std::vector<double>> extra(spans, std::vector<double>(bands, 0.0));
  for (int s = 0; s < spans; ++s) {
    const double mid_phi = 0.5 * (cuts[s] + cuts[s + 1]);
    for (int b = 0; b < bands; ++b) {
      const double mid_e = 0.5 * (levels[b] + levels[b + 1]);
      double w = base;
      for (const auto* r : ranges)
        if (r->contains_azimuth(mid_phi) && r->elevation0 <= mid_e && mid_e <= r->elevation1)
          w = std::max(w, r->weight);
      extra[s][b] = w - base;
    }
  }

  SceneProjection p;
  for (int i = 0; i < 3; ++i) p.m[4 * i] = base * 2 * kPi / 3;
  for (int s = 0; s < spans; ++s)
    for (int b = 0; b < bands; ++b)
      if (extra[s][b] > 0) {
        const auto box = box_moments(levels[b], levels[b + 1], cuts[s], cuts[s + 1]);
        for (int i = 0; i < 9; ++i) p.m[i] += extra[s][b] * box[i];
      }
  std::array<double, 9> inv{};
  if (!invert3(p.m, inv))
    fail("scene",
         "the light ranges have no extent (every range is a line or a point) and "
         "epsilon is 0: nothing to fit a shadowed normal to; give a range some width, "
         "or epsilon > 0");
  for (int i = 0; i < 9; ++i) {
    p.a[i] = base * 2 * kPi / 3 * inv[i];
    p.c[i] = 2 * kPi / directions * inv[i];
  }

  // Per slice [phi_k - dphi/2, phi_k + dphi/2]: each band's weight is the extra weight averaged
  // over the slice's width (the slice integral is taken at phi_k, the midpoint rule).
  const double dphi = 2 * kPi / directions;
  p.bands.resize(directions);
  for (int k = 0; k < directions; ++k) {
    const double lo = k * dphi, hi = (k + 1) * dphi;
    std::vector<double> w(bands, 0.0);
    for (int s = 0; s < spans; ++s) {
      const double overlap = std::min(hi, cuts[s + 1]) - std::max(lo, cuts[s]);
      if (overlap <= 0) continue;
      for (int b = 0; b < bands; ++b) w[b] += extra[s][b] * overlap / dphi;
    }
    for (int b = 0; b < bands; ++b) {
      if (!(w[b] > 0)) continue;
      auto& out = p.bands[k];
      if (!out.empty() && out.back().weight == w[b] && out.back().elevation1 == levels[b])
        out.back().elevation1 = levels[b + 1];  // adjacent, same weight: one band
      else
        out.push_back({levels[b], levels[b + 1], w[b]});
    }
  }
  return p;
}

}  // namespace hbake

namespace hbake {
namespace {

json number_schema(const double (&range)[2], double fallback, const char* description,
                   bool exclusive_low = false) {
  json s = {{"type", "number"},
            {"maximum", range[1]},
            {"default", fallback},
            {"description", description}};
  s[exclusive_low ? "exclusiveMinimum" : "minimum"] = range[0];
  return s;
}

// A number (a fixed light) or [from, to] within the range.
json interval_schema(const double (&range)[2], const char* description) {
  const json n = {{"type", "number"}, {"minimum", range[0]}, {"maximum", range[1]}};
  return {
      {"oneOf",
       json::array({n, json{{"type", "array"}, {"items", n}, {"minItems", 2}, {"maxItems", 2}}})},
      {"description", description}};
}

}  // namespace

json scene_schema() {
  const Interreflection ir;
  const json directional = {
      {"type", "object"},
      {"additionalProperties", false},
      {"required", json::array({"type", "elevation"})},
      {"properties",
       {{"type", {{"const", "directional"}}},
        {"elevation", interval_schema(kElevation,
                                      "degrees above the surface: a fixed light's, or "
                                      "[from, to] (from <= to)")},
        {"azimuth", interval_schema(kAzimuth,
                                    "degrees counter-clockwise from +x: a fixed "
                                    "light's, or [from, to] (may wrap); none: all")},
        {"weight", number_schema(kWeight, 1.0, "relative intensity", true)},
        {"sun_radius", number_schema(kSunRadius, kDefaultSunRadius,
                                     "angular radius of a fixed light's disk, "
                                     "degrees (soft shadow edge)")}}},
      {"description", "a light from a direction or a range of directions"}};
  const json sky = {{"type", "object"},
                    {"additionalProperties", false},
                    {"required", json::array({"type"})},
                    {"properties",
                     {{"type", {{"const", "sky"}}},
                      {"weight", number_schema(kWeight, 1.0, "relative intensity", true)}}},
                    {"description", "a uniform sky over the hemisphere (at most one)"}};
  const json interreflection = {
      {"type", "object"},
      {"additionalProperties", false},
      {"properties",
       {{"bounces",
         {{"type", "integer"},
          {"minimum", kBounces[0]},
          {"maximum", kBounces[1]},
          {"default", ir.bounces},
          {"description", "bounces of light between texels (METHOD 7)"}}},
        {"albedo",
         {{"oneOf", json::array({json{{"type", "number"}, {"minimum", 0.0}, {"maximum", 1.0}},
                                 json{{"const", "map"}}})},
          {"default", ir.albedo},
          {"description", "every texel's albedo, or \"map\": the job's albedo image"}}},
        {"ao",
         {{"type", "boolean"},
          {"default", ir.ao},
          {"description", "the ao map includes the bounced light"}}}}},
      {"description", "one or more bounces of light (an optional effect)"}};
  return {{"type", "object"},
          {"additionalProperties", false},
          {"required", json::array({"lights"})},
          {"properties",
           {{"lights",
             {{"type", "array"},
              {"minItems", 1},
              {"maxItems", kMaxLights},
              {"items", {{"oneOf", json::array({directional, sky})}}},
              {"description", "the lights the maps will see; at most " +
                                  std::to_string(kMaxRanges) + " directional ranges, one sky"}}},
            {"interreflection", interreflection},
            {"epsilon",
             {{"type", "number"},
              {"minimum", kEpsilon[0]},
              {"maximum", kEpsilon[1]},
              {"default", Scene{}.epsilon},
              {"description", "weight of the hemisphere outside the lights"}}}}},
          {"description",
           "the light the maps will see (METHOD 9); the plan fits shadowed_normal to it and "
           "skips what it cannot need"}};
}

}  // namespace hbake
