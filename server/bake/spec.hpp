// The bake spec: parsed and validated once, at submission, into a typed struct; nothing
// downstream looks at JSON again (DESIGN "Job spec"). Parsing throws Error(invalid_spec) whose
// field() is the JSON path of the offending key ("horizon.directions").
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bake/maps.hpp"
#include "bake/spec_data.hpp"

namespace hbake {

const char* quality_name(Quality q);
const char* algorithm_name(Algorithm a);

// The spec as the engine takes it: its data (spec_data.hpp), and its normalised JSON.
struct BakeSpec : SpecData {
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
