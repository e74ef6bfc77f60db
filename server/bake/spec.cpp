#include "bake/spec.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "common/error.hpp"
#include "spec/spec_fields.hpp"

namespace hbake {
namespace {

using nlohmann::json;
using spec::FieldKind;
using spec::SpecField;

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

// A choice field's value as the enum in the order of its choices, and back.
template <class Enum>
Enum choice_of(const char* key, const json& v) {
  return static_cast<Enum>(spec::choice_index(spec::field(key), v));
}
template <class Enum>
json name_of(const char* key, Enum value) {
  return spec::field(key).choices.at(static_cast<std::size_t>(value));
}

// Where a field of the table lives in BakeSpec: how the parser sets it from its checked value,
// and how the normalised spec reads it back. A field without one is a map parameter, kept in
// BakeSpec::params. (outputs and scene are parsed on their own: they need the map table and
// the scene parser.)
struct Binding {
  const char* key;
  void (*set)(BakeSpec& s, const json& v);
  json (*get)(const BakeSpec& s);  // null: not in the normalised spec (an alias)
};

// Engine presets (format.preset): the tangent-space convention each engine's importer expects.
bool preset_wants_y_down(const json& preset) {
  return preset == "unreal";
}

const std::vector<Binding>& bindings() {
  static const std::vector<Binding> table = {
      {"depth", [](BakeSpec& s, const json& v) { s.depth = v.get<double>(); },
       [](const BakeSpec& s) { return json(s.depth); }},
      {"borders", [](BakeSpec& s, const json& v) { s.borders = choice_of<Borders>("borders", v); },
       [](const BakeSpec& s) { return name_of("borders", s.borders); }},
      // The quality preset first expands into the horizon block; horizon keys then override it.
      {"quality",
       [](BakeSpec& s, const json& v) {
         s.quality = choice_of<Quality>("quality", v);
         s.horizon = preset_horizon(s.quality);
       },
       [](const BakeSpec& s) { return name_of("quality", s.quality); }},
      {"horizon.algorithm",
       [](BakeSpec& s, const json& v) {
         s.horizon.algorithm = choice_of<Algorithm>("horizon.algorithm", v);
       },
       [](const BakeSpec& s) { return name_of("horizon.algorithm", s.horizon.algorithm); }},
      {"horizon.directions",
       [](BakeSpec& s, const json& v) { s.horizon.directions = v.get<int>(); },
       [](const BakeSpec& s) { return json(s.horizon.directions); }},
      {"horizon.steps", [](BakeSpec& s, const json& v) { s.horizon.steps = v.get<int>(); },
       [](const BakeSpec& s) { return json(s.horizon.steps); }},
      {"horizon.max_distance",
       [](BakeSpec& s, const json& v) {
         s.horizon.max_distance =
             v.is_null() ? std::optional<double>() : std::optional<double>(v.get<double>());
       },
       [](const BakeSpec& s) {
         return s.horizon.max_distance ? json(*s.horizon.max_distance) : json(nullptr);
       }},
      {"horizon.map_azimuths",
       [](BakeSpec& s, const json& v) { s.horizon.map_azimuths = v.get<int>(); },
       [](const BakeSpec& s) { return json(s.horizon.map_azimuths); }},
      {"bent_normal.weighting",
       [](BakeSpec& s, const json& v) {
         s.bent_weighting = choice_of<BentWeighting>("bent_normal.weighting", v);
       },
       [](const BakeSpec& s) { return name_of("bent_normal.weighting", s.bent_weighting); }},
      {"rnm.shadowed", [](BakeSpec& s, const json& v) { s.rnm_shadowed = v.get<bool>(); },
       [](const BakeSpec& s) { return json(s.rnm_shadowed); }},
      {"preview", [](BakeSpec& s, const json& v) { s.preview = v.get<bool>(); },
       [](const BakeSpec& s) { return json(s.preview); }},
      {"format.preset",
       [](BakeSpec& s, const json& v) { s.format.normal_y_down = preset_wants_y_down(v); },
       nullptr},
      {"format.file",
       [](BakeSpec& s, const json& v) {
         s.format.file = choice_of<io::FileFormat>("format.file", v);
       },
       [](const BakeSpec& s) { return name_of("format.file", s.format.file); }},
      {"format.type",
       [](BakeSpec& s, const json& v) {
         s.format.type = choice_of<io::PixelType>("format.type", v);
       },
       [](const BakeSpec& s) { return name_of("format.type", s.format.type); }},
      {"format.normal_y",
       [](BakeSpec& s, const json& v) {
         s.format.normal_y_down = choice_of<int>("format.normal_y", v) == 1;
       },
       [](const BakeSpec& s) { return name_of("format.normal_y", int{s.format.normal_y_down}); }},
      {"format.encoding",
       [](BakeSpec& s, const json& v) {
         s.format.offset_encoding = choice_of<int>("format.encoding", v) == 1;
       },
       [](const BakeSpec& s) { return name_of("format.encoding", int{s.format.offset_encoding}); }},
      {"format.compression",
       [](BakeSpec& s, const json& v) { s.format.compression = v.get<std::string>(); },
       [](const BakeSpec& s) { return json(s.format.compression); }},
      {"channel", [](BakeSpec& s, const json& v) { s.channel = v.get<std::string>(); },
       [](const BakeSpec& s) { return json(s.channel); }},
      {"priority", [](BakeSpec& s, const json& v) { s.priority = v.get<int>(); },
       [](const BakeSpec& s) { return json(s.priority); }},
      {"device", [](BakeSpec& s, const json& v) { s.device = v.get<std::string>(); },
       [](const BakeSpec& s) { return json(s.device); }},
  };
  return table;
}

const Binding* binding_of(std::string_view key) {
  for (const Binding& b : bindings())
    if (key == b.key) return &b;
  return nullptr;
}

bool is_scalar(const SpecField& f) {
  return f.kind != FieldKind::map_list && f.kind != FieldKind::scene;
}

// Every scalar row of the table either binds to a member of BakeSpec or is a map parameter, and
// never both: a row added without either is a bug, refused at the first parse.
void check_every_row_has_a_home() {
  for (const SpecField& f : spec::spec_fields()) {
    if (!is_scalar(f)) continue;
    const bool bound = binding_of(f.key) != nullptr;
    if (bound == f.parameter)
      throw std::logic_error(std::string("spec field '") + f.key +
                             (bound ? "' is bound to BakeSpec and marked a parameter"
                                    : "' has neither a BakeSpec member nor the parameter mark"));
  }
}

std::vector<MapKind> parse_outputs(const json& o) {
  if (!o.is_array() || o.empty()) fail("outputs", "must be a non-empty array of map names");
  std::vector<MapKind> outputs;
  for (std::size_t i = 0; i < o.size(); ++i) {
    const std::string field = "outputs[" + std::to_string(i) + "]";
    if (!o[i].is_string()) fail(field, "must be a string");
    const MapDescriptor* map = find_map(o[i].get<std::string>());
    if (!map) fail(field, "'" + o[i].get<std::string>() + "' is not one of " + join(map_names()));
    if (std::find(outputs.begin(), outputs.end(), map->kind) != outputs.end())
      fail(field, std::string("'") + map_name(map->kind) + "' is listed twice");
    outputs.push_back(map->kind);
  }
  return outputs;
}

// The scene decides the maps of a spec without outputs: light ranges -> shadowed_normal, fixed
// lights -> shadow, a sky (or bounce light into AO) -> ao.
std::vector<MapKind> outputs_for(const Scene& scene) {
  std::vector<MapKind> outputs;
  if (scene.has_ranges()) outputs.push_back(MapKind::shadowed_normal);
  if (!scene.fixed_lights().empty()) outputs.push_back(MapKind::shadow);
  const auto& ir = scene.interreflection;
  if (scene.sky || (ir && ir->bounces > 0 && ir->ao)) outputs.push_back(MapKind::ao);
  return outputs;
}

// The value a spec gives for field `f`, or null when it gives none. A group's object is checked
// (an object, with no unknown key) when its first field is looked up.
const json* given_value(const json& j, const SpecField& f, std::set<std::string>& groups_checked) {
  if (f.group().empty()) return j.contains(f.key) ? &j[f.key] : nullptr;
  const std::string group(f.group());
  if (!j.contains(group)) return nullptr;
  const json& g = j[group];
  if (groups_checked.insert(group).second) {
    if (!g.is_object()) fail(group, "must be an object");
    reject_unknown_keys(g, group, spec::keys_of(group));
  }
  const std::string name(f.name());
  return g.contains(name) ? &g[name] : nullptr;
}

void apply_field(BakeSpec& spec, const SpecField& f, const json& v, bool outputs_given) {
  switch (f.kind) {
    case FieldKind::map_list:
      spec.outputs = parse_outputs(v);
      return;
    case FieldKind::scene:
      if (v.is_null()) return;
      spec.scene = parse_scene(v, "scene");
      if (!outputs_given) spec.outputs = outputs_for(*spec.scene);
      return;
    default:
      break;
  }
  const json checked = spec::checked_value(f, v);
  if (const Binding* b = binding_of(f.key))
    b->set(spec, checked);
  else
    spec.params.set(f.key, checked);
}

// What one field cannot tell alone: the combinations a bake could not run, refused now and
// naming the field, not by the bake.
void check_combinations(const BakeSpec& spec) {
  // A 16-bit PNG or TIFF holds at most 4 channels: refuse now, not in the writer after the bake.
  if (spec.format.file != io::FileFormat::exr)
    for (MapKind k : spec.outputs) {
      const std::size_t channels = map_info(k).channels(spec).size();
      if (channels > 4)
        fail("format.file", "'" + name_of("format.file", spec.format.file).get<std::string>() +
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
}

// Places `value` at the field's path in `out` (creating its group's object).
void put(json& out, const SpecField& f, json value) {
  if (f.group().empty())
    out[f.key] = std::move(value);
  else
    out[std::string(f.group())][std::string(f.name())] = std::move(value);
}

}  // namespace

const char* quality_name(Quality q) {
  return spec::field("quality").choices.at(static_cast<std::size_t>(q)).c_str();
}

const char* algorithm_name(Algorithm a) {
  return spec::field("horizon.algorithm").choices.at(static_cast<std::size_t>(a)).c_str();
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

BakeSpec parse_spec(const json& j) {
  static const bool table_checked = (check_every_row_has_a_home(), true);
  (void)table_checked;
  if (!j.is_object()) fail("spec", "must be a JSON object");
  reject_unknown_keys(j, "", spec::keys_of(""));
  BakeSpec spec;
  std::set<std::string> groups_checked;
  std::set<std::string> given;
  try {
    for (const SpecField& f : spec::spec_fields())
      if (const json* v = given_value(j, f, groups_checked)) {
        apply_field(spec, f, *v, given.count("outputs") > 0);
        given.insert(f.key);
      }
  } catch (const spec::FieldError& e) {
    throw Error(ErrorCode::invalid_spec, e.what(), e.field());
  }
  // A search radius is the march's: a preset's sweep (unlimited range) gives way to it.
  if (spec.horizon.max_distance && given.count("horizon.max_distance") &&
      !given.count("horizon.algorithm") && spec.horizon.algorithm == Algorithm::sweep)
    spec.horizon.algorithm = Algorithm::march;
  check_combinations(spec);
  return spec;
}

nlohmann::json BakeSpec::to_json() const {
  json outs = json::array();
  for (MapKind k : outputs) outs.push_back(map_name(k));
  json out{{"outputs", outs}};
  for (const SpecField& f : spec::spec_fields()) {
    if (!is_scalar(f) || !f.normalised) continue;
    const Binding* b = binding_of(f.key);
    put(out, f, b ? b->get(*this) : params.value(f.key));
  }
  // Only when there is one: a spec without a scene normalises as before it existed, so the
  // request hashes (Idempotency-Key) of jobs stored earlier still match.
  if (scene) out["scene"] = scene_to_json(*scene);
  return out;
}

json spec_schema() {
  // Defaults are those of a spec with no keys (the production preset), as the parser fills them.
  const json d = parse_spec(json::object()).to_json();
  json properties = json::object();
  for (const spec::SpecGroup& g : spec::spec_groups())
    properties[g.key] = {{"type", "object"},
                         {"additionalProperties", false},
                         {"properties", json::object()},
                         {"description", g.description}};
  for (const SpecField& f : spec::spec_fields()) {
    if (f.kind == FieldKind::map_list) {
      properties[f.key] = {{"type", "array"},     {"minItems", 1},
                           {"uniqueItems", true}, {"items", {{"enum", map_names()}}},
                           {"default", d[f.key]}, {"description", f.description}};
      continue;
    }
    if (f.kind == FieldKind::scene) {
      const json scene = scene_schema();
      properties[f.key] = {{"oneOf", json::array({json{{"type", "null"}}, scene})},
                           {"description", scene["description"]}};
      continue;
    }
    const json fallback =
        d.value(json::json_pointer("/" + std::string(f.group()) + (f.group().empty() ? "" : "/") +
                                   std::string(f.name())),
                json(nullptr));
    const json prop = spec::field_schema(f, fallback);
    if (f.group().empty())
      properties[f.key] = prop;
    else
      properties[std::string(f.group())]["properties"][std::string(f.name())] = prop;
  }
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
