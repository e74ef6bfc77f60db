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

std::string joined(const std::vector<std::string>& items, const char* separator) {
  std::string out;
  for (const auto& i : items) out += (out.empty() ? "" : separator) + i;
  return out;
}

// A default as the flag takes it: 0.05, wrap, shadowed_normal,ao,normal.
std::string flag_value_text(const json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_array()) {
    std::vector<std::string> items;
    for (const auto& i : v) items.push_back(flag_value_text(i));
    return joined(items, ",");
  }
  return v.dump();
}

}  // namespace

std::string flag_value_name(const SpecField& f) {
  if (f.kind == FieldKind::choice) return joined(f.choices, "|");
  return f.flag_type;
}

std::string flag_help(const SpecField& f) {
  std::string help = f.flag_help;
  std::vector<std::string> facts;
  if (f.kind == FieldKind::map_list) facts.push_back("maps: " + joined(f.choices, ", "));
  if (f.kind == FieldKind::integer)
    facts.push_back(std::to_string(static_cast<int>(f.lo)) + "-" +
                    std::to_string(static_cast<int>(f.hi)));
  const bool has_default = !f.fallback.is_null() && f.flag_style != FlagStyle::set_true &&
                           f.flag_style != FlagStyle::set_false;
  if (has_default && f.from_preset)
    facts.push_back("default set by --quality: " + flag_value_text(f.fallback) + " in production");
  else if (has_default)
    facts.push_back("default " + flag_value_text(f.fallback));
  if (!facts.empty()) help += " (" + joined(facts, "; ") + ")";
  return help;
}

namespace {

// An option whose value, once given, is the field's (unset means "not given", so the spec
// file's field stays).
template <typename T>
void add_value(CLI::App& app, const SpecField& f, SpecFlags& flags) {
  app.add_option_function<T>(
         f.flag, [&flags, key = std::string(f.key)](const T& v) { flags.given[key] = v; },
         flag_help(f))
      ->type_name(flag_value_name(f));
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
             flag_help(f))
          ->type_name(flag_value_name(f));
      return;
    case FlagStyle::json_file:
      return add_value<std::string>(app, f, flags);
    case FlagStyle::set_true:
    case FlagStyle::set_false: {
      const bool value = f.flag_style == FlagStyle::set_true;
      app.add_flag_callback(
          f.flag, [&flags, key, value] { flags.given[key] = value; }, flag_help(f));
      return;
    }
  }
}

}  // namespace

void add_spec_flags(CLI::App& app, SpecFlags& f, SpecFlagSet set) {
  app.add_option("--spec", f.spec_file,
                 "a bake spec (JSON file) to start from; the flags given override its fields")
      ->type_name("FILE");
  for (const SpecField& field : spec::spec_fields())
    if (set == SpecFlagSet::service || !field.service_only) add_flag_for(app, field, f);
  app.add_option("--albedo", f.albedo_file,
                 "the surface's colour for bounce light (a scene with interreflection albedo "
                 "\"map\"): an image the height map's size, values 0-1 (RGB: its luminance), "
                 "linear")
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
