// The bake spec: parsed and validated once, at submission, into a typed struct; nothing
// downstream looks at JSON again (DESIGN "Job spec"). Parsing throws Error(invalid_spec) whose
// field() is the JSON path of the offending key ("horizon.directions").
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bake/maps.hpp"
#include "bake/scene.hpp"
#include "common/height_field.hpp"
#include "io/map_writer.hpp"

namespace hbake {

// The values of the spec table's map parameters (fields without a member of BakeSpec), by key.
class SpecParams {
 public:
  SpecParams();  // every parameter at its default
  int integer(const std::string& key) const;
  double number(const std::string& key) const;
  const nlohmann::json& value(const std::string& key) const;
  // Sets a parameter (as parse_spec does once checked); std::logic_error for a key that is not
  // one (a bug, not a user's error).
  void set(const std::string& key, nlohmann::json value);
  const nlohmann::json& all() const { return values_; }

 private:
  nlohmann::json values_ = nlohmann::json::object();  // key -> value
};

// The enums below are in the order of their field's choices in the spec table.
enum class Quality { draft, production, reference, custom };
// march: the device kernel. exact: the CPU double-precision reference (exact horizons).
// sweep: exact horizons at unlimited range on the device (line sweep, horizon_sweep.cl).
enum class Algorithm { march, sweep, exact };
enum class BentWeighting { cosine, uniform };

const char* quality_name(Quality q);
const char* algorithm_name(Algorithm a);

// Defaults of a struct built in code: the production preset's (the sweep), what users get;
// parse_spec starts from the spec's quality preset. steps apply when a spec switches to the march.
struct HorizonSettings {
  Algorithm algorithm = Algorithm::sweep;
  int directions = 32;  // azimuths for the integration
  int steps = 64;       // march samples per direction
  // Search radius as a fraction of the texture width (like depth): resolution independent.
  std::optional<double> max_distance;
  int map_azimuths = 8;  // channels of the horizon map
};

struct FormatSettings {
  io::FileFormat file = io::FileFormat::exr;
  io::PixelType type = io::PixelType::half;
  bool normal_y_down = false;    // "-Y" (DirectX, Unreal): y flipped at output only
  bool offset_encoding = false;  // "offset": vector maps stored as 0.5 v + 0.5 (EXR too)
  // EXR: "auto" (default) PIZ for maps of several channels, ZIP for one (map_file.cpp
  // exr_compression; measured per map in docs/encode-benchmarks.md), else none|zip|zips|piz.
  std::string compression = "auto";
};

struct BakeSpec {
  std::vector<MapKind> outputs{MapKind::shadowed_normal, MapKind::ao, MapKind::normal};
  double depth = 0.05;  // height 1.0 = depth x texture width
  Borders borders = Borders::wrap;
  Quality quality = Quality::production;
  HorizonSettings horizon;
  BentWeighting bent_weighting = BentWeighting::cosine;
  // rnm: self-shadowed weights (METHOD 5) or the classic unshadowed ones, max(0, N.b_i).
  bool rnm_shadowed = true;
  // Map parameters (curvature.radius, ...): the fields of the spec table (server/spec) that
  // only a map's own code reads, by key; every one present, with its default when not given.
  SpecParams params;
  // Also write preview.png: the maps side by side and a lit render (bake/preview.hpp).
  bool preview = false;
  FormatSettings format;
  std::string channel = "auto";  // which channel of the height image (io::ReadOptions)
  int priority = 50;
  std::string device = "any";
  // The lights the maps will see (METHOD 9); none: the whole hemisphere, the seed's projection.
  std::optional<Scene> scene;

  bool wants(MapKind kind) const;
  // shadowed_normal is fitted over the scene's light domain (not the seed's hemisphere).
  bool uses_scene_projection() const;
  nlohmann::json to_json() const;  // normalised: every field explicit, presets expanded
};

// The horizon block a quality preset expands to (custom: the production values).
HorizonSettings preset_horizon(Quality q);

// Parses and validates. Unknown keys, wrong types and out-of-range values are errors that name
// the field. Missing keys take the defaults above; `quality` expands first, then explicit
// horizon fields override it.
BakeSpec parse_spec(const nlohmann::json& j);

// The JSON Schema (draft 2020-12) of what parse_spec accepts: every key, its type, range, choices
// and default (a spec with no keys), built from the parser's own tables (GET /v1/spec-schema;
// tests check the parser against it both ways).
nlohmann::json spec_schema();

}  // namespace hbake
