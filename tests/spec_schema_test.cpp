// GET /v1/spec-schema's document against the parser, both ways: every choice, bound and type the
// schema states is what parse_spec accepts and refuses (naming the field), and every object's
// properties are exactly the keys the parser allows (its "unknown key (allowed: ...)" message).
// Tools build forms and validate specs from the schema; a drift would send them wrong specs.
#include <gtest/gtest.h>

#include <functional>
#include <set>
#include <sstream>

#include "bake/maps.hpp"
#include "bake/spec.hpp"
#include "common/error.hpp"
#include "spec/spec_fields.hpp"

namespace hbake {
namespace {

using nlohmann::json;

// Where a property lives in a spec: a function from the value to a whole spec, and its field.
struct Slot {
  std::string field;
  std::function<json(const json&)> place;
};

std::optional<std::string> refusal(const json& spec) {
  try {
    parse_spec(spec);
    return std::nullopt;
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::invalid_spec);
    return e.field();
  }
}

void accepted(const Slot& s, const json& v) {
  const auto why = refusal(s.place(v));
  EXPECT_FALSE(why) << s.field << " = " << v.dump() << " refused (" << why.value_or("") << ")";
}

void refused(const Slot& s, const json& v) {
  const auto why = refusal(s.place(v));
  ASSERT_TRUE(why) << s.field << " = " << v.dump() << " accepted";
  EXPECT_EQ(why->substr(0, s.field.size()), s.field) << v.dump() << " refused as " << *why;
}

bool is_type(const json& prop, const char* type) {
  if (!prop.contains("type")) return false;
  const json& t = prop["type"];
  return t.is_array() ? std::find(t.begin(), t.end(), type) != t.end() : t == type;
}

// Checks one scalar property: its choices, bounds and type, accepted and refused as stated.
void check_scalar(const json& prop, const Slot& s) {
  SCOPED_TRACE(s.field);
  if (prop.contains("enum")) {
    for (const auto& v : prop["enum"]) accepted(s, v);
    refused(s, "not-a-choice");
    refused(s, 7);
    return;
  }
  if (prop.contains("const")) {
    accepted(s, prop["const"]);
    return;
  }
  if (prop.contains("oneOf")) {
    for (const auto& alt : prop["oneOf"]) {
      if (alt.contains("const") || alt.contains("type")) check_scalar(alt, s);
    }
    return;
  }
  if (is_type(prop, "boolean")) {
    accepted(s, true);
    accepted(s, false);
    refused(s, "yes");
    return;
  }
  if (is_type(prop, "integer")) {
    const int lo = prop["minimum"], hi = prop["maximum"];
    accepted(s, lo);
    accepted(s, hi);
    refused(s, lo - 1);
    refused(s, hi + 1);
    refused(s, lo + 0.5);
    refused(s, "1");
    return;
  }
  if (is_type(prop, "number")) {
    const double hi = prop["maximum"];
    if (prop.contains("exclusiveMinimum")) {
      const double lo = prop["exclusiveMinimum"];
      refused(s, lo);
      accepted(s, lo + 1e-3);
    } else {
      const double lo = prop["minimum"];
      accepted(s, lo);
      refused(s, lo - std::max(1e-3, std::abs(lo) * 0.5));
    }
    accepted(s, hi);
    refused(s, hi + std::max(1.0, std::abs(hi)));
    refused(s, "1");
    if (is_type(prop, "null")) accepted(s, nullptr);
    return;
  }
  if (is_type(prop, "array") && prop.contains("items") && prop["items"].contains("type")) {
    // [from, to] of numbers in a range.
    const json& n = prop["items"];
    const double lo = n["minimum"], hi = n["maximum"];
    accepted(s, json::array({lo, hi}));
    refused(s, json::array({lo}));
    refused(s, json::array({lo, hi + 1}));
    return;
  }
  if (is_type(prop, "string")) {
    refused(s, 5);
    if (prop.value("minLength", 0) > 0) refused(s, "");
    return;
  }
  ADD_FAILURE() << s.field << ": a property this test does not know how to check: " << prop.dump();
}

// The keys the parser allows in an object, from its message for an unknown one.
std::set<std::string> allowed_keys(const Slot& object_slot) {
  const json with_unknown = object_slot.place(json{{"zz_unknown", 1}});
  try {
    parse_spec(with_unknown);
  } catch (const Error& e) {
    const std::string m = e.what();
    const auto at = m.find("allowed: ");
    if (at == std::string::npos) return {};
    std::set<std::string> keys;
    std::stringstream list(m.substr(at + 9, m.rfind(')') - at - 9));
    for (std::string k; std::getline(list, k, ',');)
      keys.insert(k.substr(k.find_first_not_of(' ')));
    return keys;
  }
  ADD_FAILURE() << object_slot.field << ": an unknown key was accepted";
  return {};
}

// Walks an object schema: its keys against the parser's, then each property. `place` puts an
// object's members (merged over `base`) where the object lives.
void check_object(const json& schema, const std::string& field, const json& base,
                  const std::function<json(const json&)>& place) {
  SCOPED_TRACE(field.empty() ? "(spec)" : field);
  std::set<std::string> keys;
  for (const auto& [k, v] : schema["properties"].items()) keys.insert(k);
  EXPECT_EQ(allowed_keys({field,
                          [&](const json& extra) {
                            json o = base;
                            o.update(extra);
                            return place(o);
                          }}),
            keys);
  EXPECT_EQ(schema["additionalProperties"], false);
  for (const auto& item : schema["properties"].items()) {
    const std::string key = item.key();
    const json& prop = item.value();
    const std::string f = field.empty() ? key : field + "." + key;
    auto at = [base, place, key](const json& v) {
      json o = base;
      o[key] = v;
      return place(o);
    };
    if (prop.contains("properties")) {
      check_object(prop, f, json::object(), at);
    } else if (key == "outputs" || key == "lights" || key == "scene") {
      continue;  // checked by their own tests below
    } else {
      check_scalar(prop, {f, at});
    }
  }
}

const json& schema() {
  static const json s = spec_schema();
  return s;
}

TEST(SpecSchema, EveryPropertyStatesWhatTheParserAcceptsAndRefuses) {
  check_object(schema(), "", json::object(), [](const json& o) { return o; });
}

TEST(SpecSchema, OutputsAreTheMapTableAndRefuseRepeatsAndEmptiness) {
  const json& p = schema()["properties"]["outputs"];
  EXPECT_EQ(p["items"]["enum"].get<std::vector<std::string>>(), map_names());
  EXPECT_TRUE(p["uniqueItems"].get<bool>());
  EXPECT_EQ(p["minItems"], 1);
  const json fixed_light = {
      {"lights", {{{"type", "directional"}, {"elevation", 40}, {"azimuth", 10}}}}};
  for (const auto& name : map_names()) {
    json spec = {{"outputs", {name}}};
    if (name == "shadow") spec["scene"] = fixed_light;  // the scene's fixed lights' visibility
    EXPECT_FALSE(refusal(spec)) << name;
  }
  EXPECT_EQ(refusal({{"outputs", json::array()}}), "outputs");
  EXPECT_EQ(refusal({{"outputs", {"ao", "ao"}}}), "outputs[1]");
  EXPECT_EQ(refusal({{"outputs", {"nope"}}}), "outputs[0]");
}

TEST(SpecSchema, DefaultsAreWhatASpecWithoutKeysBakes) {
  const json d = parse_spec(json::object()).to_json();
  const json& p = schema()["properties"];
  for (const char* k : {"depth", "borders", "quality", "preview", "channel", "priority", "device"})
    EXPECT_EQ(p[k]["default"], d[k]) << k;
  EXPECT_EQ(p["outputs"]["default"], d["outputs"]);
  EXPECT_EQ(p["horizon"]["properties"]["directions"]["default"], 32);
  EXPECT_EQ(p["horizon"]["properties"]["algorithm"]["default"], "sweep");
  EXPECT_EQ(p["format"]["properties"]["file"]["default"], "exr");
}

// The field table's own defaults and map names, which the flags' --help states (the C++ client
// shows them without the engine), are the parser's: a spec without keys, and the map table.
TEST(SpecSchema, TheFlagsHelpStatesTheParsersDefaultsAndMaps) {
  const json d = parse_spec(json::object()).to_json();
  const spec::SpecField& outputs = spec::field("outputs");
  EXPECT_EQ(outputs.choices, map_names());
  EXPECT_EQ(outputs.fallback, d["outputs"]);
  int checked = 0;
  for (const spec::SpecField& f : spec::spec_fields()) {
    if (!f.flag || f.kind == spec::FieldKind::map_list || f.kind == spec::FieldKind::scene)
      continue;
    const std::string pointer =
        "/" + std::string(f.group()) + (f.group().empty() ? "" : "/") + std::string(f.name());
    EXPECT_EQ(f.fallback, d.value(json::json_pointer(pointer), json(nullptr))) << f.key;
    ++checked;
  }
  EXPECT_GE(checked, 18);
}

TEST(SpecSchema, SceneLightsAndInterreflectionStateTheParsersRanges) {
  const json& scene = schema()["properties"]["scene"]["oneOf"][1];
  ASSERT_EQ(scene["type"], "object");
  EXPECT_FALSE(refusal({{"scene", nullptr}}));
  // The scene object's own keys and scalars, with one light so that it parses.
  const json one_light = {{"lights", {{{"type", "sky"}}}}};
  check_object(scene, "scene", one_light, [](const json& o) { return json{{"scene", o}}; });
  const json& lights = scene["properties"]["lights"];
  EXPECT_EQ(refusal({{"scene", {{"lights", json::array()}}}}), "scene.lights");
  json many = json::array();
  for (int i = 0; i <= lights["maxItems"].get<int>(); ++i)
    many.push_back({{"type", "directional"}, {"elevation", 30}, {"azimuth", i}});
  EXPECT_EQ(refusal({{"scene", {{"lights", many}}}}), "scene.lights");
  // Each kind of light: its keys and scalars, placed as the first light.
  for (const auto& kind : lights["items"]["oneOf"]) {
    const std::string type = kind["properties"]["type"]["const"];
    SCOPED_TRACE(type);
    json base = {{"type", type}};
    if (type == "directional") base["elevation"] = 30;
    for (const auto& r : kind["required"]) EXPECT_TRUE(base.contains(r.get<std::string>()));
    check_object(kind, "scene.lights[0]", base, [](const json& l) {
      return json{{"scene", {{"lights", {l}}}}};
    });
  }
}

TEST(SpecSchema, IsAJsonSchemaDocumentWithADescriptionPerProperty) {
  EXPECT_EQ(schema()["$schema"], "https://json-schema.org/draft/2020-12/schema");
  EXPECT_EQ(schema()["type"], "object");
  std::function<void(const json&, const std::string&)> walk = [&](const json& s,
                                                                  const std::string& at) {
    if (!s.is_object() || !s.contains("properties")) return;
    for (const auto& [k, p] : s["properties"].items()) {
      if (k != "type") {
        EXPECT_TRUE(p.contains("description")) << at << "." << k;
      }
      walk(p, at + "." + k);
      if (p.contains("oneOf"))
        for (const auto& alt : p["oneOf"]) walk(alt, at + "." + k);
      if (p.contains("items") && p["items"].contains("oneOf"))
        for (const auto& alt : p["items"]["oneOf"]) walk(alt, at + "." + k + "[]");
    }
  };
  walk(schema(), "");
}

}  // namespace
}  // namespace hbake
