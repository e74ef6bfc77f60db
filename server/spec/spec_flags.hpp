// The command-line flags that build a bake spec, for `hbake submit` and `hbaked bake`/`plan`:
// one per field of the spec table that has one (spec_fields.hpp), plus --spec FILE (read first,
// each flag given then overrides its field) and --albedo FILE (an input, not a field). Nothing is
// validated here beyond each value's type; the server validates every field once (parse_spec)
// and names the bad one.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "spec/spec_fields.hpp"

#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace hbake::cli {

// "normal, ao,," -> {"normal", "ao"}: items trimmed of spaces and tabs, empty items dropped.
std::vector<std::string> split_list(std::string_view list);

struct SpecFlags {
  std::string spec_file;  // --spec FILE: the base, read first
  // The fields given on the command line, by key ("horizon.directions"), as the flag set them
  // (a --scene FILE as its path; apply_spec_flags reads it).
  std::map<std::string, nlohmann::json> given;
  // --albedo FILE: the job's albedo image (scene.interreflection.albedo "map"); not a spec
  // field: `hbaked bake` reads it beside the height map, `hbake submit` uploads it as part
  // 'albedo'.
  std::optional<std::string> albedo_file;
};

// Which flags a command offers: a job for the service takes them all; a bake or plan on this
// machine (`hbaked bake`, `hbaked plan`) not those of fields only the service's queue reads
// (SpecField::service_only: --priority).
enum class SpecFlagSet { service, one_shot };

// Adds the spec flags of `set` to `command`; parsing fills `flags`.
void add_spec_flags(CLI::App& command, SpecFlags& flags, SpecFlagSet set = SpecFlagSet::service);

// A field's flag in --help (and README's flag list): the value's name, its choices for a choice
// ("wrap|clamp"), else the table's ("N"); and the help line: the table's words, then the range,
// the maps an --outputs list takes and the default, each read from the row the parser checks.
std::string flag_value_name(const spec::SpecField& field);
std::string flag_help(const spec::SpecField& field);

// `base` (a spec file's JSON, or {}) with every given flag applied. A non-object where a flag
// sets a nested field ("horizon": 3) is replaced by an object.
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
