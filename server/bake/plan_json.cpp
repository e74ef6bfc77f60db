#include "bake/plan_json.hpp"

#include <string>

#include "common/error.hpp"

namespace hbake {
namespace {

using nlohmann::json;

constexpr const char* kFormat = "hbake.plan/1";

[[noreturn]] void malformed(const std::string& what) {
  throw Error(ErrorCode::internal, "a stored plan is malformed: " + what, "plan");
}

Accumulator accumulator_named(const std::string& name) {
  for (const AccumulatorInfo& a : accumulator_table())
    if (name == a.name) return a.id;
  malformed("unknown accumulator '" + name + "'");
}

MapKind map_named(const std::string& name) {
  const MapDescriptor* d = find_map(name);
  if (!d) malformed("unknown map '" + name + "'");
  return d->kind;
}

void read_plan(const json& j, Plan& p) {
  p.on_device = j.at("on_device").get<bool>();
  p.normals = j.at("normals").get<bool>();
  p.horizon_integrate = j.at("horizon_integrate").get<bool>();
  p.horizon_map = j.at("horizon_map").get<bool>();
  p.light_shadows = j.at("light_shadows").get<bool>();
  for (const json& a : j.at("accumulators")) p.accumulators.push_back(accumulator_named(a));
  for (const json& m : j.at("surface_maps")) p.surface_maps.push_back(map_named(m));
  p.stages = j.at("stages").get<std::vector<std::string>>();
  p.no_shadow = j.at("no_shadow").get<bool>();
  p.search_slope = j.at("search_slope").is_null() ? -INFINITY : j["search_slope"].get<double>();
  p.bounces = j.at("bounces").get<int>();
  p.bounce_c = j.at("bounce_c").get<bool>();
  p.bounce_ao = j.at("bounce_ao").get<bool>();
  p.bounce_steps = j.at("bounce_steps").get<int>();
  for (const json& e : j.at("effects"))
    p.effects.emplace_back(e.at("name").get<std::string>(), e.at("detail").get<std::string>());
  for (const json& d : j.at("decisions"))
    p.decisions.push_back({d.at("name").get<std::string>(), d.at("runs").get<bool>(),
                           d.at("reason").get<std::string>()});
  if (const json& s = j.at("surface"); !s.is_null())
    p.surface = SurfaceFacts{s.at("max_slope").get<double>()};
}

}  // namespace

json plan_to_json(const Plan& p) {
  json accumulators = json::array(), surface_maps = json::array(), effects = json::array(),
       decisions = json::array();
  for (Accumulator a : p.accumulators) accumulators.push_back(accumulator_info(a).name);
  for (MapKind m : p.surface_maps) surface_maps.push_back(map_name(m));
  for (const auto& [name, detail] : p.effects)
    effects.push_back({{"name", name}, {"detail", detail}});
  for (const StageDecision& d : p.decisions)
    decisions.push_back({{"name", d.name}, {"runs", d.runs}, {"reason", d.reason}});
  return {{"format", kFormat},
          {"on_device", p.on_device},
          {"normals", p.normals},
          {"horizon_integrate", p.horizon_integrate},
          {"horizon_map", p.horizon_map},
          {"light_shadows", p.light_shadows},
          {"accumulators", accumulators},
          {"surface_maps", surface_maps},
          {"stages", p.stages},
          {"no_shadow", p.no_shadow},
          {"search_slope", std::isfinite(p.search_slope) ? json(p.search_slope) : json(nullptr)},
          {"bounces", p.bounces},
          {"bounce_c", p.bounce_c},
          {"bounce_ao", p.bounce_ao},
          {"bounce_steps", p.bounce_steps},
          {"effects", effects},
          {"decisions", decisions},
          {"surface", p.surface ? json{{"max_slope", p.surface->max_slope}} : json(nullptr)}};
}

std::optional<Plan> plan_from_json(const json& j) {
  if (!j.is_object() || j.value("format", std::string()) != kFormat) return std::nullopt;
  Plan p;
  try {
    read_plan(j, p);
  } catch (const json::exception& e) {
    malformed(e.what());
  }
  return p;
}

}  // namespace hbake
