// The bake spec a submit sends: a spec file's JSON with the command-line flags laid over it.
// Nothing is validated here; the server validates every field once and names the bad one.
#pragma once

#include <nlohmann/json.hpp>

#include <filesystem>
#include <optional>
#include <string>

namespace hbake::client {

// One member per `hbake submit` flag; set members override the field named in the comment.
struct SpecOverrides {
  std::optional<std::string> outputs;   // "ao,normal" -> outputs: ["ao", "normal"]
  std::optional<double> depth;          // depth
  std::optional<std::string> borders;   // borders
  std::optional<std::string> quality;   // quality
  std::optional<int> directions;        // horizon.directions
  std::optional<int> steps;             // horizon.steps
  std::optional<std::string> normal_y;  // format.normal_y
  std::optional<int> priority;          // priority
};

// Reads a spec file (throws ClientError(usage) naming the file when it cannot be read or is not
// a JSON object).
nlohmann::json read_spec_file(const std::filesystem::path& path);

// `base` (the file's JSON, or {}) with every set override applied.
nlohmann::json build_spec(nlohmann::json base, const SpecOverrides& overrides);

}  // namespace hbake::client
