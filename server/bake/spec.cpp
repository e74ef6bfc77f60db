#include "bake/spec.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "common/error.hpp"

namespace hbake {
namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::string& field, const std::string& message) {
  throw Error(ErrorCode::invalid_spec, field + ": " + message, field);
}

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

void reject_unknown_keys(const json& object, const std::string& path,
                         const std::vector<std::string>& allowed) {
  for (const auto& [key, value] : object.items()) {
    if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
      // An empty key still needs a field name the caller can show (found by fuzz_spec).
      const std::string name = key.empty() ? "\"\"" : key;
      fail(path.empty() ? name : path + "." + name, "unknown key (allowed: " + join(allowed) + ")");
    }
  }
}

const json& object_at(const json& parent, const std::string& key, const std::string& path) {
  const json& v = parent.at(key);
  if (!v.is_object()) fail(path, "must be an object");
  return v;
}

std::string string_at(const json& v, const std::string& path) {
  if (!v.is_string()) fail(path, "must be a string");
  return v.get<std::string>();
}

template <class Enum>
Enum choice_at(const json& v, const std::string& path,
               const std::vector<std::pair<std::string, Enum>>& choices) {
  const std::string s = string_at(v, path);
  std::vector<std::string> names;
  for (const auto& [name, value] : choices) {
    if (name == s) return value;
    names.push_back(name);
  }
  fail(path, "'" + s + "' is not one of " + join(names));
}

double number_at(const json& v, const std::string& path, double lo, double hi) {
  if (!v.is_number()) fail(path, "must be a number");
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi)
    fail(path, "must be in [" + json(lo).dump() + ", " + json(hi).dump() + "], got " + v.dump());
  return x;
}

int integer_at(const json& v, const std::string& path, int lo, int hi) {
  if (!v.is_number_integer()) fail(path, "must be an integer");
  const auto x = v.get<long long>();
  if (x < lo || x > hi)
    fail(path, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
                   std::to_string(x));
  return static_cast<int>(x);
}

const std::vector<std::pair<std::string, Quality>> kQualities = {
    {"draft", Quality::draft},
    {"production", Quality::production},
    {"reference", Quality::reference},
    {"custom", Quality::custom}};
const std::vector<std::pair<std::string, Algorithm>> kAlgorithms = {
    {"march", Algorithm::march}, {"sweep", Algorithm::sweep}, {"exact", Algorithm::exact}};
const std::vector<std::pair<std::string, Borders>> kBorders = {{"wrap", Borders::wrap},
                                                               {"clamp", Borders::clamp}};
const std::vector<std::pair<std::string, BentWeighting>> kWeightings = {
    {"cosine", BentWeighting::cosine}, {"uniform", BentWeighting::uniform}};
const std::vector<std::pair<std::string, io::FileFormat>> kFiles = {
    {"exr", io::FileFormat::exr},
    {"png16", io::FileFormat::png16},
    {"tiff16", io::FileFormat::tiff16}};
const std::vector<std::pair<std::string, io::PixelType>> kTypes = {
    {"half", io::PixelType::half}, {"float", io::PixelType::float32}};
const std::vector<std::pair<std::string, bool>> kNormalY = {{"+Y", false}, {"-Y", true}};
const std::vector<std::pair<std::string, bool>> kEncodings = {{"signed", false}, {"offset", true}};
// Engine presets: the tangent-space convention each engine's importer expects.
const std::vector<std::pair<std::string, bool>> kEnginePresets = {
    {"unreal", true}, {"unity", false}, {"blender", false}, {"gltf", false}};
const std::vector<std::string> kCompressions = {"auto", "none", "zip", "zips", "piz"};
const std::vector<std::string> kChannels = {"auto", "0", "1", "2", "3", "R", "G", "B", "A", "Y"};

// Ranges: the parser checks them and spec_schema() publishes them, from these.
struct IntRange {
  int lo, hi;
};
struct NumberRange {
  double lo, hi;
};
// At least 4 directions: with fewer, the quadrature cannot represent the hemisphere (|c| > 1 was
// reached at 1 direction) and the cosine lobe's azimuthal sum is no longer consistent.
constexpr IntRange kDirections{4, 4096};
constexpr IntRange kSteps{1, 4096};
constexpr NumberRange kMaxDistance{1e-6, 1e6};
constexpr IntRange kMapAzimuths{1, 64};
constexpr IntRange kCurvatureRadius{1, 16};
constexpr IntRange kPriority{0, 100};
constexpr NumberRange kDepth{0.0, 1e4};  // exclusive at 0

template <class Enum>
std::string name_of(const std::vector<std::pair<std::string, Enum>>& table, Enum value) {
  for (const auto& [name, v] : table)
    if (v == value) return name;
  return "?";
}

void parse_horizon(const json& h, HorizonSettings& out) {
  reject_unknown_keys(h, "horizon",
                      {"algorithm", "directions", "steps", "max_distance", "map_azimuths"});
  if (h.contains("algorithm"))
    out.algorithm = choice_at(h["algorithm"], "horizon.algorithm", kAlgorithms);
  if (h.contains("directions"))
    out.directions =
        integer_at(h["directions"], "horizon.directions", kDirections.lo, kDirections.hi);
  if (h.contains("steps"))
    out.steps = integer_at(h["steps"], "horizon.steps", kSteps.lo, kSteps.hi);
  if (h.contains("max_distance")) {
    if (h["max_distance"].is_null())
      out.max_distance.reset();
    else
      out.max_distance =
          number_at(h["max_distance"], "horizon.max_distance", kMaxDistance.lo, kMaxDistance.hi);
    if (out.max_distance && *out.max_distance <= 0.0)
      fail("horizon.max_distance", "must be > 0 or null (unlimited)");
  }
  if (h.contains("map_azimuths"))
    out.map_azimuths =
        integer_at(h["map_azimuths"], "horizon.map_azimuths", kMapAzimuths.lo, kMapAzimuths.hi);
}

void parse_format(const json& f, FormatSettings& out) {
  reject_unknown_keys(f, "format",
                      {"file", "type", "normal_y", "encoding", "compression", "preset"});
  if (f.contains("preset"))
    out.normal_y_down = choice_at(f["preset"], "format.preset", kEnginePresets);
  if (f.contains("file")) out.file = choice_at(f["file"], "format.file", kFiles);
  if (f.contains("type")) out.type = choice_at(f["type"], "format.type", kTypes);
  if (f.contains("normal_y"))
    out.normal_y_down = choice_at(f["normal_y"], "format.normal_y", kNormalY);
  if (f.contains("encoding"))
    out.offset_encoding = choice_at(f["encoding"], "format.encoding", kEncodings);
  if (f.contains("compression")) {
    out.compression = string_at(f["compression"], "format.compression");
    if (std::find(kCompressions.begin(), kCompressions.end(), out.compression) ==
        kCompressions.end())
      fail("format.compression", "'" + out.compression + "' is not one of " + join(kCompressions) +
                                     " (lossy codecs damage data maps)");
  }
}

}  // namespace

const char* quality_name(Quality q) {
  switch (q) {
    case Quality::draft:
      return "draft";
    case Quality::production:
      return "production";
    case Quality::reference:
      return "reference";
    case Quality::custom:
      return "custom";
  }
  return "?";
}

const char* algorithm_name(Algorithm a) {
  switch (a) {
    case Algorithm::march:
      return "march";
    case Algorithm::sweep:
      return "sweep";
    case Algorithm::exact:
      return "exact";
  }
  return "?";
}

HorizonSettings preset_horizon(Quality q) {
  HorizonSettings h;
  switch (q) {
    // Chosen from the Pareto front of docs/accuracy.md: the sweep is both faster and more
    // accurate than the march at these settings. steps apply when a spec switches to the march.
    case Quality::draft:
      h.algorithm = Algorithm::sweep;
      h.directions = 16;
      h.steps = 32;
      break;
    case Quality::production:
    case Quality::custom:
      h.algorithm = Algorithm::sweep;
      h.directions = 32;
      h.steps = 64;
      break;
    case Quality::reference:
      h.algorithm = Algorithm::exact;
      h.directions = 1024;
      h.steps = 64;  // unused by the exact path
      break;
  }
  return h;
}

bool BakeSpec::uses_scene_projection() const {
  return scene && wants(MapKind::shadowed_normal) && scene->has_ranges() &&
         !scene->whole_hemisphere();
}

bool BakeSpec::wants(MapKind kind) const {
  return std::find(outputs.begin(), outputs.end(), kind) != outputs.end();
}

BakeSpec parse_spec(const json& j) {
  if (!j.is_object()) fail("spec", "must be a JSON object");
  reject_unknown_keys(j, "",
                      {"outputs", "depth", "borders", "quality", "horizon", "bent_normal", "rnm",
                       "curvature", "preview", "format", "channel", "priority", "device", "scene"});
  BakeSpec spec;
  if (j.contains("outputs")) {
    const json& o = j["outputs"];
    if (!o.is_array() || o.empty()) fail("outputs", "must be a non-empty array of map names");
    spec.outputs.clear();
    for (std::size_t i = 0; i < o.size(); ++i) {
      const std::string field = "outputs[" + std::to_string(i) + "]";
      const MapDescriptor* map = find_map(string_at(o[i], field));
      if (!map) fail(field, "'" + o[i].get<std::string>() + "' is not one of " + join(map_names()));
      const MapKind kind = map->kind;
      if (spec.wants(kind))
        fail("outputs[" + std::to_string(i) + "]",
             std::string("'") + map_name(kind) + "' is listed twice");
      spec.outputs.push_back(kind);
    }
  }
  if (j.contains("scene") && !j["scene"].is_null()) {
    spec.scene = parse_scene(j["scene"], "scene");
    if (!j.contains("outputs")) {
      // The scene decides: light ranges -> shadowed_normal, fixed lights -> shadow, a sky -> ao.
      spec.outputs.clear();
      if (spec.scene->has_ranges()) spec.outputs.push_back(MapKind::shadowed_normal);
      if (!spec.scene->fixed_lights().empty()) spec.outputs.push_back(MapKind::shadow);
      const auto& ir = spec.scene->interreflection;
      if (spec.scene->sky || (ir && ir->bounces > 0 && ir->ao)) spec.outputs.push_back(MapKind::ao);
    }
  }
  if (j.contains("depth")) spec.depth = number_at(j["depth"], "depth", kDepth.lo, kDepth.hi);
  if (spec.depth <= 0.0) fail("depth", "must be > 0");
  if (j.contains("borders")) spec.borders = choice_at(j["borders"], "borders", kBorders);
  if (j.contains("quality")) spec.quality = choice_at(j["quality"], "quality", kQualities);
  spec.horizon = preset_horizon(spec.quality);
  if (j.contains("horizon")) {
    const json& h = object_at(j, "horizon", "horizon");
    parse_horizon(h, spec.horizon);
    // A search radius is the march's: a preset's sweep (unlimited range) gives way to it.
    if (spec.horizon.max_distance && !h.contains("algorithm") &&
        spec.horizon.algorithm == Algorithm::sweep)
      spec.horizon.algorithm = Algorithm::march;
  }
  if (j.contains("bent_normal")) {
    const json& b = object_at(j, "bent_normal", "bent_normal");
    reject_unknown_keys(b, "bent_normal", {"weighting"});
    if (b.contains("weighting"))
      spec.bent_weighting = choice_at(b["weighting"], "bent_normal.weighting", kWeightings);
  }
  if (j.contains("rnm")) {
    const json& r = object_at(j, "rnm", "rnm");
    reject_unknown_keys(r, "rnm", {"shadowed"});
    if (r.contains("shadowed")) {
      if (!r["shadowed"].is_boolean()) fail("rnm.shadowed", "must be true or false");
      spec.rnm_shadowed = r["shadowed"].get<bool>();
    }
  }
  if (j.contains("curvature")) {
    const json& c = object_at(j, "curvature", "curvature");
    reject_unknown_keys(c, "curvature", {"radius"});
    if (c.contains("radius"))
      spec.curvature_radius =
          integer_at(c["radius"], "curvature.radius", kCurvatureRadius.lo, kCurvatureRadius.hi);
  }
  if (j.contains("preview")) {
    if (!j["preview"].is_boolean()) fail("preview", "must be true or false");
    spec.preview = j["preview"].get<bool>();
  }
  if (j.contains("format")) parse_format(object_at(j, "format", "format"), spec.format);
  if (j.contains("channel")) {
    spec.channel = string_at(j["channel"], "channel");
    if (std::find(kChannels.begin(), kChannels.end(), spec.channel) == kChannels.end())
      fail("channel", "must be auto, 0-3, R, G, B, A or Y");
  }
  if (j.contains("priority"))
    spec.priority = integer_at(j["priority"], "priority", kPriority.lo, kPriority.hi);
  if (j.contains("device")) {
    spec.device = string_at(j["device"], "device");
    if (spec.device.empty()) fail("device", "must not be empty (use \"any\")");
  }
  // A 16-bit PNG or TIFF holds at most 4 channels: refuse now, not in the writer after the bake.
  if (spec.format.file != io::FileFormat::exr)
    for (MapKind k : spec.outputs) {
      const std::size_t channels = map_info(k).channels(spec).size();
      if (channels > 4)
        fail("format.file", "'" + name_of(kFiles, spec.format.file) +
                                "' holds at most 4 channels; '" + map_name(k) + "' has " +
                                std::to_string(channels) +
                                " (use exr, or horizon.map_azimuths <= 4)");
    }
  for (std::size_t i = 0; i < spec.outputs.size(); ++i)
    if (spec.outputs[i] == MapKind::shadow && (!spec.scene || spec.scene->fixed_lights().empty()))
      fail("outputs[" + std::to_string(i) + "]",
           "'shadow' is the visibility of the scene's fixed lights: give the spec a scene with "
           "at least one (a directional light with one elevation and one azimuth)");
  // A singular fit is refused now, naming the scene, not by the bake.
  if (spec.uses_scene_projection()) scene_projection(*spec.scene, spec.horizon.directions);
  if (spec.horizon.algorithm == Algorithm::sweep && spec.horizon.max_distance)
    fail("horizon.max_distance",
         "the sweep finds horizons at unlimited range; use algorithm 'march' for a radius");
  return spec;
}

nlohmann::json BakeSpec::to_json() const {
  json outs = json::array();
  for (MapKind k : outputs) outs.push_back(map_name(k));
  json out{{"outputs", outs},
           {"depth", depth},
           {"borders", name_of(kBorders, borders)},
           {"quality", quality_name(quality)},
           {"horizon",
            {{"algorithm", algorithm_name(horizon.algorithm)},
             {"directions", horizon.directions},
             {"steps", horizon.steps},
             {"max_distance", horizon.max_distance ? json(*horizon.max_distance) : json(nullptr)},
             {"map_azimuths", horizon.map_azimuths}}},
           {"bent_normal", {{"weighting", name_of(kWeightings, bent_weighting)}}},
           {"rnm", {{"shadowed", rnm_shadowed}}},
           {"curvature", {{"radius", curvature_radius}}},
           {"preview", preview},
           {"format",
            {{"file", name_of(kFiles, format.file)},
             {"type", name_of(kTypes, format.type)},
             {"normal_y", format.normal_y_down ? "-Y" : "+Y"},
             {"encoding", format.offset_encoding ? "offset" : "signed"},
             {"compression", format.compression}}},
           {"channel", channel},
           {"priority", priority},
           {"device", device}};
  // Only when there is one: a spec without a scene normalises as before it existed, so the
  // request hashes (Idempotency-Key) of jobs stored earlier still match.
  if (scene) out["scene"] = scene_to_json(*scene);
  return out;
}

}  // namespace hbake

namespace hbake {
namespace {

template <class Enum>
json names_of(const std::vector<std::pair<std::string, Enum>>& table) {
  json out = json::array();
  for (const auto& [name, value] : table) out.push_back(name);
  return out;
}

json choice(const json& names, const json& fallback, const char* description) {
  return {{"enum", names}, {"default", fallback}, {"description", description}};
}

json integer(IntRange r, const json& fallback, const char* description) {
  return {{"type", "integer"},
          {"minimum", r.lo},
          {"maximum", r.hi},
          {"default", fallback},
          {"description", description}};
}

json object(json properties, const char* description) {
  return {{"type", "object"},
          {"additionalProperties", false},
          {"properties", std::move(properties)},
          {"description", description}};
}

}  // namespace

json spec_schema() {
  // Defaults are those of a spec with no keys (the production preset), as the parser fills them.
  const json d = parse_spec(json::object()).to_json();
  json maps = json::array();
  for (const auto& n : map_names()) maps.push_back(n);
  const json horizon = object(
      {{"algorithm", choice(names_of(kAlgorithms), d["horizon"]["algorithm"],
                            "how horizons are found: the exact sweep (unlimited range), the march "
                            "(a search radius), or exact (the CPU reference)")},
       {"directions", integer(kDirections, d["horizon"]["directions"],
                              "azimuths D of the integration; the error falls about 4x per "
                              "doubling")},
       {"steps", integer(kSteps, d["horizon"]["steps"], "march samples per direction")},
       {"max_distance",
        {{"type", json::array({"number", "null"})},
         {"minimum", kMaxDistance.lo},
         {"maximum", kMaxDistance.hi},
         {"default", nullptr},
         {"description",
          "search radius as a fraction of the width (the march's); null: unlimited"}}},
       {"map_azimuths",
        integer(kMapAzimuths, d["horizon"]["map_azimuths"], "azimuths K of the horizon map")}},
      "the horizon search; its defaults come from `quality`, and keys given here override them");
  const json format =
      object({{"file", choice(names_of(kFiles), d["format"]["file"], "file format of the maps")},
              {"type", choice(names_of(kTypes), d["format"]["type"], "EXR sample type")},
              {"normal_y",
               choice(names_of(kNormalY), d["format"]["normal_y"],
                      "+Y: OpenGL (y up the image); -Y: DirectX, Unreal (y flipped at output)")},
              {"encoding", choice(names_of(kEncodings), d["format"]["encoding"],
                                  "vector maps in EXR: signed values, or offset 0.5 v + 0.5")},
              {"compression", choice(kCompressions, d["format"]["compression"],
                                     "EXR compression (lossless only); auto picks per map")},
              {"preset",
               {{"enum", names_of(kEnginePresets)},
                {"description", "an engine's tangent-space convention (sets normal_y)"}}}},
             "how the maps are written");
  json scene = scene_schema();
  json properties = {
      {"outputs",
       {{"type", "array"},
        {"minItems", 1},
        {"uniqueItems", true},
        {"items", {{"enum", maps}}},
        {"default", d["outputs"]},
        {"description", "the maps to bake (a scene without outputs picks them)"}}},
      {"depth",
       {{"type", "number"},
        {"exclusiveMinimum", kDepth.lo},
        {"maximum", kDepth.hi},
        {"default", d["depth"]},
        {"description", "how high height 1.0 is, in units of the texture width"}}},
      {"borders",
       choice(names_of(kBorders), d["borders"],
              "wrap: tileable, horizons see across seams; clamp: rays end at the border")},
      {"quality", choice(names_of(kQualities), d["quality"],
                         "preset of the horizon search: draft, production, reference; custom: "
                         "production's values, for specs that set horizon keys")},
      {"horizon", horizon},
      {"bent_normal",
       object({{"weighting", choice(names_of(kWeightings), d["bent_normal"]["weighting"],
                                    "cosine: normalize(c); uniform: Landis, the mean visible "
                                    "direction")}},
              "bent normal options")},
      {"rnm", object({{"shadowed",
                       {{"type", "boolean"},
                        {"default", d["rnm"]["shadowed"]},
                        {"description", "self-shadowed weights (Valve's SSBump)"}}}},
                     "radiosity normal map options")},
      {"curvature", object({{"radius", integer(kCurvatureRadius, d["curvature"]["radius"],
                                               "texels of the curvature stencil")}},
                           "curvature options")},
      {"preview",
       {{"type", "boolean"},
        {"default", d["preview"]},
        {"description", "also write preview.png: the maps and a lit render"}}},
      {"format", format},
      {"channel", choice(kChannels, d["channel"],
                         "the image channel holding heights; auto: channel 0, or RGB luminance")},
      {"priority", integer(kPriority, d["priority"], "higher runs first; FIFO within one")},
      {"device",
       {{"type", "string"},
        {"minLength", 1},
        {"default", d["device"]},
        {"description", "a device id (pocl:0), host/id in a farm, or any"}}},
      {"scene",
       {{"oneOf", json::array({json{{"type", "null"}}, scene})},
        {"description", scene["description"]}}},
  };
  return {{"$schema", "https://json-schema.org/draft/2020-12/schema"},
          {"$id", "/v1/spec-schema"},
          {"title", "hbake bake spec"},
          {"description",
           "the JSON text of the `spec` part of POST /v1/jobs and POST /v1/plans; every key is "
           "optional; unknown keys are refused"},
          {"type", "object"},
          {"additionalProperties", false},
          {"properties", std::move(properties)}};
}

}  // namespace hbake
