// The bake spec's fields, each defined once: its JSON path, type, range or choices, default, how
// a quality preset treats it, its description, and its command-line flag with its help. The
// server's parser and normaliser (server/bake/spec.hpp), GET /v1/spec-schema, the flags of
// `hbaked bake`/`plan` and `hbake submit` (spec_flags.hpp) all read this table.
//
// A library of its own (hbake_spec: nlohmann-json and CLI11 only), linked by the server and the
// C++ client alike; it knows nothing of either. A map's parameter is a row here and nothing
// else: the parser keeps it in BakeSpec::params, where the map's code reads it.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace hbake::spec {

enum class FieldKind {
  number,    // a finite number in [lo, hi] (above_lo: lo itself excluded); nullable: or null
  integer,   // an integer in [lo, hi]
  boolean,   // true or false
  choice,    // one of `choices`
  text,      // a non-empty string
  map_list,  // outputs: distinct map names, at least one (the map table's: server/bake/maps.hpp)
  scene,     // the scene object (server/bake/scene.hpp parses and describes it)
};

// How a field is set on the command line.
enum class FlagStyle {
  none,       // no flag
  value,      // --flag VALUE, typed like the field
  list,       // --flag a,b,c (map_list): items trimmed, empty ones dropped
  set_true,   // --flag alone: true
  set_false,  // --flag alone: false
  json_file,  // --flag FILE: the JSON object in the file
};

struct SpecField {
  const char* key = "";  // JSON path: "depth", or "group.member" (one level of object)
  FieldKind kind = FieldKind::number;
  double lo = 0.0, hi = 0.0;
  bool above_lo = false;
  bool nullable = false;
  // choice: in the order of the server's enum; map_list: the map table's names (for --help)
  std::vector<std::string> choices = {};
  // choice: the refusal when a value is not a choice ("" for the generic "'x' is not one of a,
  // b"); a text starting with " (" is added after the generic one instead.
  const char* refusal = "";
  nlohmann::json fallback = nullptr;  // the value of a spec without keys (the production preset)
  bool from_preset = false;  // its default is the `quality` preset's (the server's preset_horizon)
  bool normalised = true;    // written by the normalised spec (false: applied once, then gone)
  // A map's own option: the typed spec keeps it in BakeSpec::params (spec_params.hpp), where the
  // map's code reads it, instead of a member of its own.
  bool parameter = false;
  // Read only by the service's queue (priority): a bake on this machine offers no flag for it.
  bool service_only = false;
  const char* description = "";  // GET /v1/spec-schema
  const char* flag = nullptr;    // "--directions"
  FlagStyle flag_style = FlagStyle::none;
  const char* flag_type = "";  // the value's name in --help ("N"); a choice shows its choices
  // What the flag does, in words for the people who bake (no document references); --help adds
  // the range, the choices and the default from the row itself (spec_flags.hpp flag_help).
  const char* flag_help = "";

  // "horizon" for "horizon.directions", "" for a top-level key; and "directions".
  std::string_view group() const;
  std::string_view name() const;
};

// An object of the spec that holds fields ("horizon", "format", ...).
struct SpecGroup {
  const char* key;
  const char* description;
};

// Every field, in the order the parser checks them (a spec with several errors names the first).
const std::vector<SpecField>& spec_fields();
const std::vector<SpecGroup>& spec_groups();
// The field at `key` ("horizon.directions"), or null.
const SpecField* find_field(std::string_view key);
// The row at `key`; std::logic_error when there is none (a key the code names must exist).
const SpecField& field(std::string_view key);
// The keys an object of the spec may hold: "" the top level (fields and groups), or a group's.
std::vector<std::string> keys_of(std::string_view group);

// A value the table refuses, naming the field and why ("must be in [4, 4096], got 2").
class FieldError : public std::runtime_error {
 public:
  FieldError(std::string field, const std::string& why)
      : std::runtime_error(field + ": " + why), field_(std::move(field)) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

// `v` checked against the row's kind, range and choices (number, integer, boolean, choice,
// text; map_list and scene are the server's to check), as the normalised spec holds it.
// `where`: the field's name in the error (default: its key). Throws FieldError.
nlohmann::json checked_value(const SpecField& f, const nlohmann::json& v,
                             const std::string& where = {});
// The index of a choice value in f.choices (after checked_value).
int choice_index(const SpecField& f, const nlohmann::json& v);

// The JSON Schema of one scalar field (type, bounds or enum, default, description).
nlohmann::json field_schema(const SpecField& f, const nlohmann::json& fallback);

}  // namespace hbake::spec
