// The command-line flags that build a bake spec, defined once for `hbake submit` and
// `hbaked bake`: the spec file is read first, then each flag given overrides its field. Nothing is
// validated here; the server validates every field once (parse_spec) and names the bad one.
//
// Its own library (hbake_spec_flags) on nlohmann_json and CLI11 only: the client links it without
// anything of the server, and hbaked links it without anything of the client.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace hbake::cli {

// "normal, ao,," -> {"normal", "ao"}: items trimmed of spaces and tabs, empty items dropped.
std::vector<std::string> split_list(std::string_view list);

// One member per spec flag; a set member overrides the field named in its comment.
struct SpecFlags {
  std::string spec_file;                      // --spec FILE: the base, read first
  std::optional<std::string> outputs;         // --outputs a,b -> outputs: ["a", "b"]
  std::optional<double> depth;                // --depth -> depth
  std::optional<std::string> borders;         // --borders -> borders
  std::optional<std::string> quality;         // --quality -> quality
  std::optional<std::string> algorithm;       // --algorithm -> horizon.algorithm
  std::optional<int> directions;              // --directions -> horizon.directions
  std::optional<int> steps;                   // --steps -> horizon.steps
  std::optional<double> max_distance;         // --max-distance -> horizon.max_distance
  std::optional<int> horizon_azimuths;        // --horizon-azimuths -> horizon.map_azimuths
  std::optional<std::string> normal_y;        // --normal-y -> format.normal_y
  std::optional<std::string> format;          // --format -> format.type
  std::optional<std::string> file;            // --file -> format.file
  std::optional<std::string> bent_weighting;  // --bent-weighting -> bent_normal.weighting
  std::optional<int> curvature_radius;        // --curvature-radius -> curvature.radius
  bool rnm_unshadowed = false;                // --rnm-unshadowed -> rnm.shadowed: false
  bool preview = false;                       // --preview -> preview: true
  std::optional<std::string> channel;         // --channel -> channel
  std::optional<std::string> device;          // --device -> device
  std::optional<int> priority;                // --priority -> priority
  std::optional<std::string> scene_file;      // --scene FILE -> scene: the file's JSON object
  // --albedo FILE: the job's albedo image (scene.interreflection.albedo "map"); not a spec
  // field: `hbaked bake` reads it beside the height map, `hbake submit` uploads it as part
  // 'albedo'.
  std::optional<std::string> albedo_file;
};

// Adds every spec flag to `command`; parsing fills `flags`.
void add_spec_flags(CLI::App& command, SpecFlags& flags);

// `base` (a spec file's JSON, or {}) with every set flag applied. A non-object where a flag sets
// a nested field ("horizon": 3) is replaced by an object.
nlohmann::json apply_spec_flags(nlohmann::json base, const SpecFlags& flags);

// A spec file that cannot be read, is not JSON, or holds no JSON object; the message names it.
class SpecFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The JSON object in a spec file. Throws SpecFileError.
nlohmann::json read_spec_file(const std::string& path);

// The spec the flags describe: read_spec_file(flags.spec_file) ({} without --spec), then
// apply_spec_flags. Throws SpecFileError.
nlohmann::json spec_from_flags(const SpecFlags& flags);

}  // namespace hbake::cli
