#include "spec/spec_fields.hpp"

#include <cmath>

namespace hbake::spec {
namespace {

using nlohmann::json;

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

using K = FieldKind;
using F = FlagStyle;

// What is baked: the maps and the lights they will see.
std::vector<SpecField> maps_and_scene() {
  return {
      {.key = "outputs",
       .kind = K::map_list,
       // The map table's names (server/bake/maps.cpp), in its order, and the maps of a spec
       // without outputs (SpecData::outputs): for --help and the flag list, which the C++ client
       // shows without the engine; tests/spec_schema_test.cpp holds them to the map table.
       .choices = {"normal", "shadowed_normal", "ao", "bent_normal", "horizon", "rnm", "curvature",
                   "shadow", "cavity"},
       .fallback = json::array({"shadowed_normal", "ao", "normal"}),
       .description = "the maps to bake (a scene without outputs picks them)",
       .flag = "--outputs",
       .flag_style = F::list,
       .flag_type = "LIST",
       .flag_help = "the maps to bake, comma-separated"},
      {.key = "scene",
       .kind = K::scene,
       .flag = "--scene",
       .flag_style = F::json_file,
       .flag_type = "FILE",
       .flag_help = "a JSON file of the lights the maps will see (a sun between two heights, fixed "
                    "lights, a sky): the bake fits shadowed_normal to them; without --outputs the "
                    "scene picks the maps"},
  };
}

// The surface: its height scale and borders, and the quality preset.
std::vector<SpecField> surface_fields() {
  return {
      {.key = "depth",
       .kind = K::number,
       .lo = 0.0,
       .hi = 1e4,
       .above_lo = true,
       .fallback = 0.05,
       .description = "how high height 1.0 is, in units of the texture width",
       .flag = "--depth",
       .flag_style = F::value,
       .flag_type = "F",
       .flag_help = "how high height 1.0 (white) stands, in texture widths"},
      {.key = "borders",
       .kind = K::choice,
       .choices = {"wrap", "clamp"},
       .fallback = "wrap",
       .description = "wrap: tileable, horizons see across seams; clamp: rays end at the border",
       .flag = "--borders",
       .flag_style = F::value,
       .flag_type = "B",
       .flag_help = "wrap: a tileable texture, shadows cross the seams; clamp: the surface ends "
                    "at the border"},
      {.key = "quality",
       .kind = K::choice,
       .choices = {"draft", "production", "reference", "custom"},
       .fallback = "production",
       .description = "preset of the horizon search: draft, production, reference; custom: "
                      "production's values, for specs that set horizon keys",
       .flag = "--quality",
       .flag_style = F::value,
       .flag_type = "Q",
       .flag_help = "how hard the bake searches for horizons: draft (fast), production, "
                    "reference (exact, slow: ground truth); custom: production's, as a base for "
                    "the search flags"},
  };
}

// The horizon search (defaults from the quality preset).
std::vector<SpecField> horizon_fields() {
  return {
      {.key = "horizon.algorithm",
       .kind = K::choice,
       .choices = {"march", "sweep", "exact"},
       .fallback = "sweep",
       .from_preset = true,
       .description = "how horizons are found: the exact sweep (unlimited range), the march (a "
                      "search radius), or exact (the CPU reference)",
       .flag = "--algorithm",
       .flag_style = F::value,
       .flag_type = "A",
       .flag_help = "how horizons are found: sweep (exact, any distance), march (up to "
                    "--max-distance), exact (on the CPU, slow)"},
      // At least 4 directions: with fewer, the quadrature cannot represent the hemisphere
      // (|c| > 1 was reached at 1 direction) and the cosine lobe's azimuthal sum is no longer
      // consistent.
      {.key = "horizon.directions",
       .kind = K::integer,
       .lo = 4,
       .hi = 4096,
       .fallback = 32,
       .from_preset = true,
       .description = "azimuths D of the integration; the error falls about 4x per doubling",
       .flag = "--directions",
       .flag_style = F::value,
       .flag_type = "N",
       .flag_help = "directions searched around each texel: more is smoother and slower"},
      {.key = "horizon.steps",
       .kind = K::integer,
       .lo = 1,
       .hi = 4096,
       .fallback = 64,
       .from_preset = true,
       .description = "march samples per direction",
       .flag = "--steps",
       .flag_style = F::value,
       .flag_type = "N",
       .flag_help = "samples per direction of the march"},
      {.key = "horizon.max_distance",
       .kind = K::number,
       .lo = 1e-6,
       .hi = 1e6,
       .nullable = true,
       .description = "search radius as a fraction of the width (the march's); null: unlimited",
       .flag = "--max-distance",
       .flag_style = F::value,
       .flag_type = "F",
       .flag_help = "how far shadows reach, in texture widths (switches to the march; default: "
                    "no limit)"},
      {.key = "horizon.map_azimuths",
       .kind = K::integer,
       .lo = 1,
       .hi = 64,
       .fallback = 8,
       .description = "azimuths K of the horizon map",
       .flag = "--horizon-azimuths",
       .flag_style = F::value,
       .flag_type = "N",
       .flag_help = "directions (channels) of the horizon map"},
  };
}

// Maps' own options (map parameters and the finalize weightings).
std::vector<SpecField> map_fields() {
  return {
      {.key = "bent_normal.weighting",
       .kind = K::choice,
       .choices = {"cosine", "uniform"},
       .fallback = "cosine",
       .description = "cosine: normalize(c); uniform: Landis, the mean visible direction",
       .flag = "--bent-weighting",
       .flag_style = F::value,
       .flag_type = "W",
       .flag_help = "the bent normal: cosine (brighter directions count more) or uniform (the "
                    "mean open direction)"},
      {.key = "rnm.shadowed",
       .kind = K::boolean,
       .fallback = true,
       .description = "self-shadowed weights (Valve's SSBump)",
       .flag = "--rnm-unshadowed",
       .flag_style = F::set_false,
       .flag_help = "rnm without shadows: the classic weights (default: self-shadowed)"},
      {.key = "curvature.radius",
       .kind = K::integer,
       .lo = 1,
       .hi = 16,
       .fallback = 1,
       .parameter = true,
       .description = "texels of the curvature stencil",
       .flag = "--curvature-radius",
       .flag_style = F::value,
       .flag_type = "N",
       .flag_help = "texels around each texel the curvature map fits: larger is smoother"},
      {.key = "cavity.radius",
       .kind = K::integer,
       .lo = 1,
       .hi = 64,
       .fallback = 4,
       .parameter = true,
       .description = "texels of the cavity window's half-width",
       .flag = "--cavity-radius",
       .flag_style = F::value,
       .flag_type = "N",
       .flag_help = "texels around each texel the cavity map compares it with: larger finds "
                    "wider dents"},
      {.key = "preview",
       .kind = K::boolean,
       .fallback = false,
       .description = "also write preview.png: the maps and a lit render",
       .flag = "--preview",
       .flag_style = F::set_true,
       .flag_help = "also write preview.png: the maps side by side and a lit render"},
  };
}

// How the maps are written.
std::vector<SpecField> format_fields() {
  return {
      // Engine presets: the tangent-space convention each engine's importer expects. Applied
      // before format.normal_y, which overrides it; the normalised spec keeps normal_y only.
      {.key = "format.preset",
       .kind = K::choice,
       .choices = {"unreal", "unity", "blender", "gltf"},
       .normalised = false,
       .description = "an engine's tangent-space convention (sets normal_y)"},
      {.key = "format.file",
       .kind = K::choice,
       .choices = {"exr", "png16", "tiff16"},
       .fallback = "exr",
       .description = "file format of the maps",
       .flag = "--file",
       .flag_style = F::value,
       .flag_type = "F",
       .flag_help = "file type of the maps: EXR, or 16-bit PNG or TIFF"},
      {.key = "format.type",
       .kind = K::choice,
       .choices = {"half", "float"},
       .fallback = "half",
       .description = "EXR sample type",
       .flag = "--format",
       .flag_style = F::value,
       .flag_type = "T",
       .flag_help = "EXR precision: half (16-bit float) or float (32-bit)"},
      {.key = "format.normal_y",
       .kind = K::choice,
       .choices = {"+Y", "-Y"},
       .fallback = "+Y",
       .description = "+Y: OpenGL (y up the image); -Y: DirectX, Unreal (y flipped at output)",
       .flag = "--normal-y",
       .flag_style = F::value,
       .flag_type = "Y",
       .flag_help = "green channel of normals: +Y up (OpenGL, Blender, Unity) or -Y (DirectX, "
                    "Unreal)"},
      {.key = "format.encoding",
       .kind = K::choice,
       .choices = {"signed", "offset"},
       .fallback = "signed",
       .description = "vector maps in EXR: signed values, or offset 0.5 v + 0.5"},
      // "auto" (default): PIZ for maps of several channels, ZIP for one (map_file.cpp
      // exr_compression; measured per map in docs/encode-benchmarks.md).
      {.key = "format.compression",
       .kind = K::choice,
       .choices = {"auto", "none", "zip", "zips", "piz"},
       .refusal = " (lossy codecs damage data maps)",
       .fallback = "auto",
       .description = "EXR compression (lossless only); auto picks per map"},
  };
}

// The job: which image channel, its queue priority and its device.
std::vector<SpecField> job_fields() {
  return {
      {.key = "channel",
       .kind = K::choice,
       .choices = {"auto", "0", "1", "2", "3", "R", "G", "B", "A", "Y"},
       .refusal = "must be auto, 0-3, R, G, B, A or Y",
       .fallback = "auto",
       .description = "the image channel holding heights; auto: the only one (a grey image, or "
                      "RGB/RGBA whose colours are equal and alpha constant; any other is refused "
                      "and asks you to choose); Y: a channel named Y, else the luminance of RGB",
       .flag = "--channel",
       .flag_style = F::value,
       .flag_type = "C",
       .flag_help = "the image channel holding the heights (auto: the only one, refusing an RGB(A) "
                    "image whose channels differ; Y: luminance of RGB)"},
      {.key = "priority",
       .kind = K::integer,
       .lo = 0,
       .hi = 100,
       .fallback = 50,
       .service_only = true,
       .description = "higher runs first; FIFO within one",
       .flag = "--priority",
       .flag_style = F::value,
       .flag_type = "N",
       .flag_help = "the job's place in the daemon's queue: higher runs first"},
      {.key = "device",
       .kind = K::text,
       .refusal = "must not be empty (use \"any\")",
       .fallback = "any",
       .description = "a device id (pocl:0), host/id in a farm, or any",
       .flag = "--device",
       .flag_style = F::value,
       .flag_type = "any|cpu|gpu|ID|HOST/ID",
       .flag_help = "where to bake: any device, a kind, a device id (hbaked devices), or host/id "
                    "for one machine of a farm"},
  };
}

// The rows, in the order the parser checks them. Defaults are the production preset's.
std::vector<SpecField> make_fields() {
  std::vector<SpecField> fields;
  for (auto part :
       {maps_and_scene, surface_fields, horizon_fields, map_fields, format_fields, job_fields}) {
    std::vector<SpecField> rows = part();
    fields.insert(fields.end(), std::make_move_iterator(rows.begin()),
                  std::make_move_iterator(rows.end()));
  }
  return fields;
}

std::string bound(double x) {
  return json(x).dump();
}

[[noreturn]] void refuse(const SpecField& f, const std::string& where, const std::string& why) {
  throw FieldError(where.empty() ? f.key : where, why);
}

json checked_number(const SpecField& f, const json& v, const std::string& where) {
  if (f.nullable && v.is_null()) return nullptr;
  if (!v.is_number()) refuse(f, where, "must be a number");
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < f.lo || x > f.hi)
    refuse(f, where, "must be in [" + bound(f.lo) + ", " + bound(f.hi) + "], got " + v.dump());
  if (f.above_lo && x <= f.lo) {
    const double lo = f.lo;
    refuse(f, where,
           "must be > " +
               (lo == std::floor(lo) ? std::to_string(static_cast<long long>(lo)) : bound(lo)));
  }
  return x;
}

json checked_integer(const SpecField& f, const json& v, const std::string& where) {
  if (!v.is_number_integer()) refuse(f, where, "must be an integer");
  const auto x = v.get<long long>();
  const auto lo = static_cast<long long>(f.lo), hi = static_cast<long long>(f.hi);
  if (x < lo || x > hi)
    refuse(f, where,
           "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
               std::to_string(x));
  return static_cast<int>(x);
}

json checked_choice(const SpecField& f, const json& v, const std::string& where) {
  if (!v.is_string()) refuse(f, where, "must be a string");
  const std::string s = v.get<std::string>();
  for (const auto& c : f.choices)
    if (c == s) return s;
  const std::string refusal = f.refusal;
  if (!refusal.empty() && refusal.rfind(" (", 0) != 0) refuse(f, where, refusal);
  refuse(f, where, "'" + s + "' is not one of " + join(f.choices) + refusal);
}

}  // namespace

std::string_view SpecField::group() const {
  const std::string_view k = key;
  const auto dot = k.find('.');
  return dot == std::string_view::npos ? std::string_view() : k.substr(0, dot);
}

std::string_view SpecField::name() const {
  const std::string_view k = key;
  const auto dot = k.find('.');
  return dot == std::string_view::npos ? k : k.substr(dot + 1);
}

const std::vector<SpecField>& spec_fields() {
  static const std::vector<SpecField> fields = make_fields();
  return fields;
}

const std::vector<SpecGroup>& spec_groups() {
  static const std::vector<SpecGroup> groups = {
      {"horizon",
       "the horizon search; its defaults come from `quality`, and keys given here override them"},
      {"bent_normal", "bent normal options"},
      {"rnm", "radiosity normal map options"},
      {"curvature", "curvature options"},
      {"cavity", "cavity options"},
      {"format", "how the maps are written"},
  };
  return groups;
}

const SpecField* find_field(std::string_view key) {
  for (const SpecField& f : spec_fields())
    if (key == f.key) return &f;
  return nullptr;
}

const SpecField& field(std::string_view key) {
  if (const SpecField* f = find_field(key)) return *f;
  throw std::logic_error("no spec field '" + std::string(key) + "'");
}

std::vector<std::string> keys_of(std::string_view group) {
  std::vector<std::string> keys;
  auto add = [&](std::string_view k) {
    for (const auto& have : keys)
      if (have == k) return;
    keys.emplace_back(k);
  };
  for (const SpecField& f : spec_fields()) {
    if (group.empty())
      add(f.group().empty() ? f.name() : f.group());
    else if (f.group() == group)
      add(f.name());
  }
  return keys;
}

json checked_value(const SpecField& f, const json& v, const std::string& where) {
  switch (f.kind) {
    case FieldKind::number:
      return checked_number(f, v, where);
    case FieldKind::integer:
      return checked_integer(f, v, where);
    case FieldKind::boolean:
      if (!v.is_boolean()) refuse(f, where, "must be true or false");
      return v;
    case FieldKind::choice:
      return checked_choice(f, v, where);
    case FieldKind::text:
      if (!v.is_string()) refuse(f, where, "must be a string");
      if (v.get<std::string>().empty()) refuse(f, where, f.refusal);
      return v;
    case FieldKind::map_list:
    case FieldKind::scene:
      break;
  }
  throw std::logic_error(std::string("spec field '") + f.key + "' is checked by the server");
}

int choice_index(const SpecField& f, const json& v) {
  for (std::size_t i = 0; i < f.choices.size(); ++i)
    if (v == f.choices[i]) return static_cast<int>(i);
  throw std::logic_error(std::string("not a choice of '") + f.key + "': " + v.dump());
}

json field_schema(const SpecField& f, const json& fallback) {
  json s;
  switch (f.kind) {
    case FieldKind::number:
      if (f.nullable)
        s["type"] = json::array({"number", "null"});
      else
        s["type"] = "number";
      s[f.above_lo ? "exclusiveMinimum" : "minimum"] = f.lo;
      s["maximum"] = f.hi;
      break;
    case FieldKind::integer:
      s["type"] = "integer";
      s["minimum"] = static_cast<int>(f.lo);
      s["maximum"] = static_cast<int>(f.hi);
      break;
    case FieldKind::boolean:
      s["type"] = "boolean";
      break;
    case FieldKind::choice:
      s["enum"] = f.choices;
      break;
    case FieldKind::text:
      s["type"] = "string";
      s["minLength"] = 1;
      break;
    case FieldKind::map_list:
    case FieldKind::scene:
      throw std::logic_error(std::string("spec field '") + f.key + "' is described by the server");
  }
  if (f.normalised) s["default"] = fallback;
  s["description"] = f.description;
  return s;
}

}  // namespace hbake::spec
