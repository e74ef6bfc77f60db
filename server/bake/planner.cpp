#include "bake/planner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "bake/cost_model.hpp"
#include "bake/height_check.hpp"

namespace hbake {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

std::string degrees(double radians) {
  return fmt("%g", std::round(radians * 180.0 / kPi * 100.0) / 100.0) + "°";
}

std::string names(const std::vector<MapKind>& maps) {
  std::string out;
  for (MapKind m : maps) out += (out.empty() ? "" : ", ") + std::string(map_name(m));
  return out;
}

std::string light_detail(const DirectionalLight& l) {
  const std::string e = l.elevation0 == l.elevation1
                            ? "elevation " + degrees(l.elevation0)
                            : "elevation " + degrees(l.elevation0) + "–" + degrees(l.elevation1);
  const std::string a = l.full_azimuth ? "every azimuth"
                        : l.azimuth0 == l.azimuth1
                            ? "azimuth " + degrees(l.azimuth0)
                            : "azimuth " + degrees(l.azimuth0) + "–" + degrees(l.azimuth1);
  return e + ", " + a + ", weight " + fmt("%g", l.weight);
}

// Outputs that need the whole hemisphere's horizons, whatever the scene's lights (ao, bent
// normals, rnm, the horizon map): every output with a horizon source but shadowed_normal.
std::vector<MapKind> hemisphere_maps(const BakeSpec& spec) {
  std::vector<MapKind> out;
  for (MapKind kind : spec.outputs) {
    const MapDescriptor& d = map_info(kind);
    if (kind == MapKind::shadowed_normal) continue;
    if (!d.accumulators(spec).empty() || d.source == MapSource::horizons) out.push_back(kind);
  }
  return out;
}

// What the outputs ask of the plan: the integrals they want (in spec order) and the maps that
// need the normals. The horizon map, the light shadows and the surface maps go straight into p.
struct OutputNeeds {
  std::vector<Accumulator> wanted;
  std::vector<MapKind> need_normals;
};

OutputNeeds scan_outputs(const BakeSpec& spec, Plan& p) {
  OutputNeeds needs;
  for (MapKind kind : spec.outputs) {
    const MapDescriptor& d = map_info(kind);
    for (Accumulator a : d.accumulators(spec)) needs.wanted.push_back(a);
    if (d.needs_normals) needs.need_normals.push_back(kind);
    p.horizon_map = p.horizon_map || d.source == MapSource::horizons;
    p.light_shadows = p.light_shadows || d.source == MapSource::lights;
    if (d.source == MapSource::surface) p.surface_maps.push_back(kind);
  }
  return needs;
}

// The effects the scene calls for.
void add_effects(const Scene* scene, Plan& p) {
  if (!scene) {
    p.effects.push_back({"hemisphere", "no scene: light from every direction above the surface"});
    return;
  }
  for (const auto& l : scene->lights)
    p.effects.push_back(l.fixed()
                            ? std::pair<std::string, std::string>{"fixed_light", light_detail(l)}
                            : std::pair<std::string, std::string>{"light_range", light_detail(l)});
  if (scene->sky) p.effects.push_back({"sky", "weight " + fmt("%g", *scene->sky)});
  if (const auto& ir = scene->interreflection; ir && ir->bounces > 0)
    p.effects.push_back(
        {"interreflection",
         std::to_string(ir->bounces) + (ir->bounces == 1 ? " bounce" : " bounces") + ", albedo " +
             (ir->albedo_map ? std::string("from the albedo map") : fmt("%g", ir->albedo))});
}

// METHOD 9: what of the scene decides whether a shadow is possible at all, and how far a march
// must look: the lowest light, where directional lights alone decide the horizons.
struct LowestLight {
  std::vector<MapKind> hemisphere;  // hemisphere_maps(spec)
  bool only_directional = false;    // lights only: no sky, no bounce, no hemisphere map
  double e_min = 0.0;               // the scene's lowest light's elevation (0: no scene)
};

LowestLight lowest_light(const BakeSpec& spec, const Scene* scene) {
  LowestLight low;
  low.hemisphere = hemisphere_maps(spec);
  const bool bounce = scene && scene->interreflection && scene->interreflection->bounces > 0;
  low.only_directional =
      scene && !scene->sky && !bounce && !scene->lights.empty() && low.hemisphere.empty();
  low.e_min = scene ? scene->min_elevation() : 0.0;
  return low;
}

// The no-shadow skip: where no texel can shadow the lowest light, nothing searches for horizons
// (p.no_shadow, and no integral is wanted). Returns the horizon stage's reason then, else "".
std::string skip_shadow_search(const BakeSpec& spec, const LowestLight& low,
                               const std::optional<SurfaceFacts>& facts, Plan& p,
                               std::vector<Accumulator>& wanted) {
  const double e_min = low.e_min;
  if (!(low.only_directional && e_min > 0.0 && facts && facts->max_slope < std::tan(e_min) &&
        (spec.wants(MapKind::shadowed_normal) || spec.wants(MapKind::shadow))))
    return {};
  p.no_shadow = true;
  p.light_shadows = false;  // every light is wholly visible: the shadow map is 1
  wanted.clear();
  return "no texel can shadow a light at or above " + degrees(e_min) + ": steepest slope " +
         fmt("%.3g", facts->max_slope) + " < tan " + degrees(e_min) + " = " +
         fmt("%.3g", std::tan(e_min)) +
         "; shadowed_normal is the normal, shadow is 1 (closed form)";
}

// METHOD 7: the bounces add to shadowed_normal, and to ao where the scene asks. Returns the
// bounce stage's reason ("" without interreflection in the scene).
std::string plan_bounces(const BakeSpec& spec, const Scene* scene, Plan& p) {
  if (!(scene && scene->interreflection)) return {};
  const Interreflection& ir = *scene->interreflection;
  p.bounce_c = ir.bounces > 0 && spec.wants(MapKind::shadowed_normal);
  p.bounce_ao = ir.bounces > 0 && ir.ao && spec.wants(MapKind::ao);
  if (p.bounce_c || p.bounce_ao) p.bounces = ir.bounces;
  p.bounce_steps = kBounceStepFactor * spec.horizon.steps;
  std::vector<MapKind> into;
  if (p.bounce_c) into.push_back(MapKind::shadowed_normal);
  if (p.bounce_ao) into.push_back(MapKind::ao);
  if (ir.bounces == 0) return "scene.interreflection.bounces is 0";
  if (into.empty())
    return std::string("no output takes bounce light (shadowed_normal, or ao with ") +
           "interreflection.ao)";
  return std::to_string(ir.bounces) + (ir.bounces == 1 ? " bounce" : " bounces") + " into " +
         names(into) +
         ": each occluded slice takes light from the point its middle occluded direction "
         "meets, which re-emits albedo x its own response (METHOD 7); " +
         (spec.horizon.algorithm == Algorithm::exact
              ? std::string("the exact horizon walk finds the points")
              : "per bounce a march (" + std::to_string(spec.horizon.directions) + " azimuths, " +
                    std::to_string(p.bounce_steps) + " steps) finds the horizons and the points");
}

// The horizon stage's reason where the horizons are searched: what integrates them, how the
// scene's lights weigh them, and how far the search looks.
std::string horizon_search_reason(const BakeSpec& spec, const Scene* scene, const LowestLight& low,
                                  const Plan& p) {
  if (!p.horizon_integrate) return "no output integrates horizons (" + names(spec.outputs) + ")";
  std::vector<MapKind> users;
  for (MapKind kind : spec.outputs)
    if (!map_info(kind).accumulators(spec).empty()) users.push_back(kind);
  const std::vector<MapKind>& hemisphere = low.hemisphere;
  const double e_min = low.e_min;
  std::string reason = std::to_string(spec.horizon.directions) + " azimuths, " +
                       algorithm_name(spec.horizon.algorithm) + ", for " + names(users);
  if (spec.uses_scene_projection())
    reason +=
        "; shadowed_normal fitted to the scene's light ranges, the rest of the "
        "hemisphere at weight " +
        fmt("%g", scene->base_weight());
  else if (scene && spec.wants(MapKind::shadowed_normal))
    reason += scene->has_ranges() ? "; the lights cover the whole hemisphere: the seed's projection"
                                  : "; no light range: shadowed_normal is the seed's hemisphere "
                                    "projection";
  if (!scene)
    reason += "; every direction of the hemisphere (no scene)";
  else if (!hemisphere.empty())
    reason += "; " + names(hemisphere) + (hemisphere.size() == 1 ? " needs" : " need") +
              " the whole hemisphere's horizons";
  else if (scene->sky)
    reason += "; the sky needs the whole hemisphere's horizons";
  if (p.search_slope > -INFINITY)
    reason += spec.horizon.algorithm == Algorithm::march
                  ? "; bounded search: every light is at or above " + degrees(e_min) +
                        ", so a march stops once nothing farther can rise above tan " +
                        degrees(e_min) + " = " + fmt("%.3g", p.search_slope) +
                        " (each texel's own bound from a max-pyramid of the heights)"
                  : "; every light is at or above " + degrees(e_min) + " (the " +
                        std::string(algorithm_name(spec.horizon.algorithm)) +
                        " finds every horizon at the same cost whatever the bound)";
  return reason;
}

// Every stage considered, in run order, with its reason: p.decisions, and p.stages for those
// that run. Algorithm exact runs the CPU reference alone.
void decide_stages(const BakeSpec& spec, const Scene* scene,
                   const std::vector<MapKind>& need_normals, const std::string& horizon_reason,
                   const std::string& bounce_reason, Plan& p) {
  auto decide = [&](const std::string& name, bool runs, std::string reason) {
    p.decisions.push_back({name, runs, std::move(reason)});
    if (runs) p.stages.push_back(name);
  };
  if (spec.horizon.algorithm == Algorithm::exact) {
    p.on_device = false;
    decide("reference", true,
           "exact horizons in double precision on the CPU (algorithm exact); " + horizon_reason +
               (p.bounces > 0 ? "; then " + bounce_reason : std::string()));
    return;
  }
  decide("upload", true, "the heights to the device");
  decide("build", true, "the kernels (one program per device, cached) and the pass's buffers");
  decide("normals", p.normals,
         p.normals ? "for " + (need_normals.empty() ? std::string("the integration")
                                                    : names(need_normals))
                   : "no output needs normals");
  decide("horizon_integrate", p.horizon_integrate, horizon_reason);
  decide("horizon_map", p.horizon_map,
         p.horizon_map ? std::to_string(spec.horizon.map_azimuths) + " azimuths for the horizon map"
                       : "no horizon map requested");
  if (spec.wants(MapKind::shadow)) {
    const std::size_t n = scene->fixed_lights().size();
    decide("shadow", p.light_shadows,
           p.light_shadows ? "the horizon toward each of " + std::to_string(n) + " fixed light" +
                                 (n == 1 ? "" : "s") + ", and the fraction of its disk above it"
                           : horizon_reason);
  }
  for (MapKind k : p.surface_maps) decide(map_name(k), true, "its own kernel over the heights");
  decide("finalize", p.normals,
         p.normals ? "the maps from the normals and the integrals" : "no finalize map requested");
  if (!bounce_reason.empty()) decide("bounce", p.bounces > 0, bounce_reason);
  decide("readback", true, "the maps from the device");
}

}  // namespace

bool Plan::accumulates(Accumulator a) const {
  return std::find(accumulators.begin(), accumulators.end(), a) != accumulators.end();
}

SurfaceFacts surface_facts(const HeightField& field, double depth, Borders borders) {
  const int w = field.width, h = field.height;
  const double scale = depth * w;  // METHOD 2: texel units
  const bool wrap = borders == Borders::wrap;
  auto at = [&](int c, int r) {
    if (wrap) {
      c = (c % w + w) % w;
      r = (r % h + h) % h;
    }
    return static_cast<double>(field.values[static_cast<std::size_t>(r) * w + c]) * scale;
  };
  // Every cell's corners (with wrap, the cells across the seams too): the gradient there is
  // the two edge differences from that corner. The steepest of them is taken squared, with one
  // square root at the end (a scan of every texel: hypot per corner cost 0.1 s at 2048^2).
  const int cells_x = wrap ? w : w - 1;
  const int cells_y = wrap ? h : h - 1;
  double steepest2 = 0.0;
  for (int r = 0; r < cells_y; ++r) {
    const float* row0 = field.values.data() + static_cast<std::size_t>(r) * w;
    const float* row1 = field.values.data() + static_cast<std::size_t>(r + 1 == h ? 0 : r + 1) * w;
    for (int c = 0; c < cells_x; ++c) {
      const int c1 = c + 1 == w ? 0 : c + 1;
      const double h00 = row0[c] * scale, h10 = row0[c1] * scale, h01 = row1[c] * scale,
                   h11 = row1[c1] * scale;
      const double top = h10 - h00, bottom = h11 - h01, left = h01 - h00, right = h11 - h10;
      const double t2 = top * top, b2 = bottom * bottom, l2 = left * left, r2 = right * right;
      steepest2 = std::max({steepest2, t2 + l2, t2 + r2, b2 + l2, b2 + r2});
    }
  }
  double steepest = std::sqrt(steepest2);
  // A one-texel-wide (or high) clamp map has cells only along the other axis.
  if (borders == Borders::clamp && (w == 1 || h == 1))
    for (int i = 0; i + 1 < std::max(w, h); ++i)
      steepest = std::max(
          steepest, w == 1 ? std::abs(at(0, i + 1) - at(0, i)) : std::abs(at(i + 1, 0) - at(i, 0)));
  return {steepest};
}

Plan plan_bake(const BakeSpec& spec, const std::optional<SurfaceFacts>& facts) {
  Plan p;
  OutputNeeds needs = scan_outputs(spec, p);
  const Scene* scene = spec.scene ? &*spec.scene : nullptr;
  add_effects(scene, p);

  // METHOD 9: the scene's lowest light decides whether a shadow is possible at all, and how
  // far a march must look.
  const LowestLight low = lowest_light(spec, scene);
  std::string horizon_reason = skip_shadow_search(spec, low, facts, p, needs.wanted);
  // Bounded only where shadowed_normal is fitted to light ranges: there the horizons below the
  // lowest light feed only the base term (weight epsilon), as lower bounds. A scene without
  // ranges keeps the seed's projection, from exact horizons.
  if (low.only_directional && low.e_min > 0.0 && !p.no_shadow && spec.uses_scene_projection())
    p.search_slope = std::tan(low.e_min);

  for (const AccumulatorInfo& a : accumulator_table())
    if (std::find(needs.wanted.begin(), needs.wanted.end(), a.id) != needs.wanted.end())
      p.accumulators.push_back(a.id);
  p.horizon_integrate = !p.accumulators.empty();
  p.normals = !needs.need_normals.empty() || p.horizon_integrate;

  const std::string bounce_reason = plan_bounces(spec, scene, p);
  if (horizon_reason.empty()) horizon_reason = horizon_search_reason(spec, scene, low, p);
  decide_stages(spec, scene, needs.need_normals, horizon_reason, bounce_reason, p);
  p.surface = facts;
  return p;
}

Plan refine_with_surface(const BakeSpec& spec, Plan plan, const SurfaceFacts& facts) {
  if (plan.surface) return plan;
  return plan_bake(spec, facts);
}

nlohmann::json explain_plan(const BakeSpec& spec, const Plan& plan, int width, int height,
                            int lanes) {
  const std::vector<StageCost> costs = stage_costs(spec, plan, width, height, lanes);
  const CostEstimate total = estimate_cost(spec, plan, width, height, lanes);
  nlohmann::json effects = nlohmann::json::array();
  for (const auto& [name, detail] : plan.effects)
    effects.push_back({{"name", name}, {"detail", detail}});
  nlohmann::json stages = nlohmann::json::array();
  for (const StageDecision& d : plan.decisions) {
    double seconds = 0.0;
    std::uint64_t bytes = 0;
    for (const StageCost& c : costs)
      if (c.name == d.name) {
        seconds = c.seconds;
        bytes = c.bytes;
      }
    stages.push_back({{"name", d.name},
                      {"runs", d.runs},
                      {"reason", d.reason},
                      {"seconds", seconds},
                      {"bytes", bytes}});
  }
  return {{"effects", effects},
          {"stages", stages},
          {"seconds", total.seconds},
          {"bytes", total.device_bytes + total.host_bytes}};
}

}  // namespace hbake

namespace hbake {

Plan plan_job(const HeightField& field, const BakeSpec& spec, const HeightField* albedo) {
  check_heights(field, spec.depth);
  check_albedo(field, albedo, spec);
  return plan_bake(spec, surface_facts(field, spec.depth, spec.borders));
}

nlohmann::json plan_for(const HeightField& field, const BakeSpec& spec, const HeightField* albedo,
                        int lanes) {
  return explain_plan(spec, plan_job(field, spec, albedo), field.width, field.height, lanes);
}

}  // namespace hbake
