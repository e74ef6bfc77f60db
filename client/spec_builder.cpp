#include "spec_builder.hpp"

#include <fstream>

#include "api_client.hpp"

namespace hbake::client {

json read_spec_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw ClientError(ErrorKind::usage, "cannot open spec file '" + path.string() + "'");
  try {
    json j = json::parse(in);
    if (!j.is_object())
      throw ClientError(ErrorKind::usage,
                        "spec file '" + path.string() + "' must hold a JSON object");
    return j;
  } catch (const json::parse_error& e) {
    throw ClientError(ErrorKind::usage,
                      "spec file '" + path.string() + "' is not valid JSON: " + e.what());
  }
}

namespace {

json split_list(const std::string& list) {
  json out = json::array();
  std::size_t start = 0;
  while (start <= list.size()) {
    const std::size_t comma = list.find(',', start);
    const std::string item = list.substr(start, comma - start);
    if (!item.empty()) out.push_back(item);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

// Sets j[object][key], replacing a non-object j[object] (the server would reject it anyway).
void set_nested(json& j, const char* object, const char* key, json value) {
  if (!j.contains(object) || !j[object].is_object()) j[object] = json::object();
  j[object][key] = std::move(value);
}

}  // namespace

json build_spec(json base, const SpecOverrides& o) {
  json j = base.is_object() ? std::move(base) : json::object();
  if (o.outputs) j["outputs"] = split_list(*o.outputs);
  if (o.depth) j["depth"] = *o.depth;
  if (o.borders) j["borders"] = *o.borders;
  if (o.quality) j["quality"] = *o.quality;
  if (o.directions) set_nested(j, "horizon", "directions", *o.directions);
  if (o.steps) set_nested(j, "horizon", "steps", *o.steps);
  if (o.normal_y) set_nested(j, "format", "normal_y", *o.normal_y);
  if (o.priority) j["priority"] = *o.priority;
  return j;
}

}  // namespace hbake::client
