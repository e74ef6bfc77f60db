#include "spec/spec_flags.hpp"

#include <algorithm>
#include <fstream>
#include <functional>

#include "spec/spec_fields.hpp"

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

using spec::FieldKind;
using spec::FlagStyle;
using spec::SpecField;

// An option whose value, once given, is the field's (unset means "not given", so the spec
// file's field stays).
template <typename T>
void add_value(CLI::App& app, const SpecField& f, SpecFlags& flags) {
  app.add_option_function<T>(
         f.flag, [&flags, key = std::string(f.key)](const T& v) { flags.given[key] = v; },
         f.flag_help)
      ->type_name(f.flag_type);
}

void add_flag_for(CLI::App& app, const SpecField& f, SpecFlags& flags) {
  const std::string key = f.key;
  switch (f.flag_style) {
    case FlagStyle::none:
      return;
    case FlagStyle::value:
      if (f.kind == FieldKind::integer) return add_value<int>(app, f, flags);
      if (f.kind == FieldKind::number) return add_value<double>(app, f, flags);
      return add_value<std::string>(app, f, flags);
    case FlagStyle::list:
      app.add_option_function<std::string>(
             f.flag, [&flags, key](const std::string& v) { flags.given[key] = split_list(v); },
             f.flag_help)
          ->type_name(f.flag_type);
      return;
    case FlagStyle::json_file:
      return add_value<std::string>(app, f, flags);
    case FlagStyle::set_true:
    case FlagStyle::set_false: {
      const bool value = f.flag_style == FlagStyle::set_true;
      app.add_flag_callback(
          f.flag, [&flags, key, value] { flags.given[key] = value; }, f.flag_help);
      return;
    }
  }
}

}  // namespace

void add_spec_flags(CLI::App& app, SpecFlags& f) {
  app.add_option("--spec", f.spec_file, "bake spec JSON file; the flags below override its fields")
      ->type_name("FILE");
  for (const SpecField& field : spec::spec_fields()) add_flag_for(app, field, f);
  app.add_option("--albedo", f.albedo_file,
                 "albedo image for interreflection (scene.interreflection.albedo \"map\"): one "
                 "channel (RGB: Rec. 709 luminance) in [0, 1], used as stored (linear), the "
                 "height map's size")
      ->type_name("FILE");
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
  for (const auto& [key, value] : f.given) {
    const SpecField& field = spec::field(key);
    json v = field.flag_style == FlagStyle::json_file
                 ? read_json_object(value.get<std::string>(), std::string(field.name()))
                 : value;
    if (field.group().empty()) {
      j[key] = std::move(v);
      continue;
    }
    // A non-object where the group belongs is replaced (the server would refuse it anyway).
    const std::string group(field.group());
    if (!j.contains(group) || !j[group].is_object()) j[group] = json::object();
    j[group][std::string(field.name())] = std::move(v);
  }
  return j;
}

json read_spec_file(const std::string& path) {
  return read_json_object(path, "spec");
}

json spec_from_flags(const SpecFlags& f) {
  return apply_spec_flags(f.spec_file.empty() ? json::object() : read_spec_file(f.spec_file), f);
}

}  // namespace hbake::cli
