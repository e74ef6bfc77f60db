#include "spec_flags.hpp"

#include <algorithm>
#include <fstream>
#include <functional>

namespace hbake::cli {

using nlohmann::json;

std::vector<std::string> split_list(std::string_view list) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= list.size()) {
    const std::size_t comma = std::min(list.find(',', start), list.size());
    std::string_view item = list.substr(start, comma - start);
    while (!item.empty() && (item.front() == ' ' || item.front() == '\t')) item.remove_prefix(1);
    while (!item.empty() && (item.back() == ' ' || item.back() == '\t')) item.remove_suffix(1);
    if (!item.empty()) out.emplace_back(item);
    start = comma + 1;
  }
  return out;
}

namespace {

// An option whose value lands in an optional: unset means "not given", so the spec file's
// field stays.
template <typename T>
CLI::Option* add_optional(CLI::App& app, const char* name, std::optional<T>& target,
                          const char* type, const char* help) {
  return app
      .add_option_function<T>(
          name, [&target](const T& v) { target = v; }, help)
      ->type_name(type);
}

// Sets j[object][key], replacing a non-object j[object] (the server would reject it anyway).
void set_nested(json& j, const char* object, const char* key, json value) {
  if (!j.contains(object) || !j[object].is_object()) j[object] = json::object();
  j[object][key] = std::move(value);
}

}  // namespace

void add_spec_flags(CLI::App& app, SpecFlags& f) {
  app.add_option("--spec", f.spec_file, "bake spec JSON file; the flags below override its fields")
      ->type_name("FILE");
  // The map names are the server's map table (MapName in GET /v1/openapi.json), not listed here.
  add_optional(app, "--outputs", f.outputs, "LIST",
               "comma-separated map names, e.g. shadowed_normal,ao,normal (README: the map table)");
  add_optional(app, "--depth", f.depth, "F", "height 1.0 = depth x texture width (default 0.05)");
  add_optional(app, "--borders", f.borders, "B", "wrap (tileable, default) | clamp");
  add_optional(app, "--quality", f.quality, "Q",
               "draft | production (default) | reference | custom");
  add_optional(app, "--algorithm", f.algorithm, "A",
               "horizon.algorithm: sweep (exact, unlimited range) | march | exact (CPU reference)");
  add_optional(app, "--directions", f.directions, "N", "horizon.directions: azimuths integrated");
  add_optional(app, "--steps", f.steps, "N", "horizon.steps: march samples per direction");
  add_optional(app, "--max-distance", f.max_distance, "F",
               "horizon.max_distance: search radius as a fraction of the width (default "
               "unlimited)");
  add_optional(app, "--horizon-azimuths", f.horizon_azimuths, "N",
               "horizon.map_azimuths: channels of the horizon map");
  add_optional(app, "--normal-y", f.normal_y, "Y", "+Y (OpenGL, default) | -Y (DirectX, Unreal)");
  add_optional(app, "--format", f.format, "T", "format.type: half (default) | float");
  add_optional(app, "--file", f.file, "F", "format.file: exr (default) | png16 | tiff16");
  add_optional(app, "--bent-weighting", f.bent_weighting, "W",
               "bent_normal.weighting: cosine (default) | uniform");
  add_optional(app, "--curvature-radius", f.curvature_radius, "N",
               "curvature.radius: half-width in texels of the curvature fit (1-16, default 1)");
  app.add_flag("--rnm-unshadowed", f.rnm_unshadowed,
               "rnm: the classic weights max(0, N.b_i) (default: self-shadowed)");
  app.add_flag("--preview", f.preview,
               "also write preview.png (maps side by side and a lit render)");
  add_optional(app, "--channel", f.channel, "C",
               "height channel: auto (default) | 0-3 | R | G | B | A | Y");
  add_optional(app, "--device", f.device, "D",
               "any (default) | cpu | gpu | a device id | host/id (one machine of a farm)");
  add_optional(app, "--priority", f.priority, "N",
               "0-100, higher runs first in the service's queue (default 50)");
  add_optional(app, "--scene", f.scene_file, "FILE",
               "scene: a JSON file of the lights the maps will see (METHOD 9: light ranges, "
               "fixed lights, sky); with --outputs omitted the scene picks the maps");
  add_optional(app, "--albedo", f.albedo_file, "FILE",
               "albedo image for interreflection (scene.interreflection.albedo \"map\"): one "
               "channel (RGB: Rec. 709 luminance) in [0, 1], used as stored (linear), the height "
               "map's size");
}

namespace {

// The JSON object in a file (`what`: "spec" or "scene", for the message). Throws SpecFileError.
json read_json_object(const std::string& path, const std::string& what) {
  std::ifstream in(path);
  if (!in) throw SpecFileError("cannot open " + what + " file '" + path + "'");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::parse_error& e) {
    throw SpecFileError(what + " file '" + path + "' is not valid JSON: " + e.what());
  }
  if (!j.is_object()) throw SpecFileError(what + " file '" + path + "' must hold a JSON object");
  return j;
}

}  // namespace

json apply_spec_flags(json base, const SpecFlags& f) {
  json j = base.is_object() ? std::move(base) : json::object();
  if (f.outputs) j["outputs"] = split_list(*f.outputs);
  if (f.depth) j["depth"] = *f.depth;
  if (f.borders) j["borders"] = *f.borders;
  if (f.quality) j["quality"] = *f.quality;
  if (f.algorithm) set_nested(j, "horizon", "algorithm", *f.algorithm);
  if (f.directions) set_nested(j, "horizon", "directions", *f.directions);
  if (f.steps) set_nested(j, "horizon", "steps", *f.steps);
  if (f.max_distance) set_nested(j, "horizon", "max_distance", *f.max_distance);
  if (f.horizon_azimuths) set_nested(j, "horizon", "map_azimuths", *f.horizon_azimuths);
  if (f.normal_y) set_nested(j, "format", "normal_y", *f.normal_y);
  if (f.format) set_nested(j, "format", "type", *f.format);
  if (f.file) set_nested(j, "format", "file", *f.file);
  if (f.bent_weighting) set_nested(j, "bent_normal", "weighting", *f.bent_weighting);
  if (f.curvature_radius) set_nested(j, "curvature", "radius", *f.curvature_radius);
  if (f.rnm_unshadowed) set_nested(j, "rnm", "shadowed", false);
  if (f.preview) j["preview"] = true;
  if (f.channel) j["channel"] = *f.channel;
  if (f.device) j["device"] = *f.device;
  if (f.priority) j["priority"] = *f.priority;
  if (f.scene_file) j["scene"] = read_json_object(*f.scene_file, "scene");
  return j;
}

json read_spec_file(const std::string& path) {
  return read_json_object(path, "spec");
}

json spec_from_flags(const SpecFlags& f) {
  return apply_spec_flags(f.spec_file.empty() ? json::object() : read_spec_file(f.spec_file), f);
}

}  // namespace hbake::cli
