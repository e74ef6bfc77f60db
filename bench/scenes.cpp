// Scenes (METHOD 9) measured (bench/scenes.sh renders docs/scenes.md and docs/scenes.png).
// For each scene of the list, on the accuracy map set (bench/procedural.hpp) at each
// --sizes: what the planner ran (the plan's stages, with runs and reason), the time of the whole
// Engine::bake and of its horizon_integrate stage (median of --repeat, every spec baked once per
// round, rounds interleaved so that drift in the machine's load hits every spec alike) and the
// device memory, beside the hemisphere-everything bake (shadowed_normal, ao, bent_normal, rnm,
// no scene) and a normal-only bake measured in the same run; and the shading error under the
// scene's own lights against the ground truth V(L) max(0, L.N), V from the reference's exact
// horizon at L's azimuth (render::ground_truth_texel), for the scene-aware bake and for the
// no-scene bake, on a fixed random sample of --texels texels per map (the same texels for every
// bake). Scene 4's fixed sun: its shadow map against the fraction of the sun's disk (the spec's
// sun_radius) above the reference's exact horizon toward it, and its shading. Scene 5 (one
// bounce, up to --bounce-max-size): the bake like the others, its shading error under the
// hemisphere's lights against a truth with the bounce light in it (a Monte-Carlo one bounce from
// exact first hits, on --bounce-texels texels), and |c_bounce - c_no_bounce|. Writes
// results.json and a few float32 render crops into --out.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include "bake/engine.hpp"
#include "bake/monte_carlo.hpp"
#include "bake/planner.hpp"
#include "bake/reference.hpp"
#include "bake/render.hpp"
#include "bake/scene.hpp"
#include "bake/spec.hpp"
#include "common/error.hpp"
#include "procedural.hpp"

namespace {

using hbake::HeightField;
using hbake::MapImage;
using hbake::render::Vec3;
using json = nlohmann::json;
constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::string loadavg() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

// ---- the specs --------------------------------------------------------------------------

json directional(json elevation, json azimuth = nullptr) {
  json l = {{"type", "directional"}, {"elevation", std::move(elevation)}};
  if (!azimuth.is_null()) l["azimuth"] = std::move(azimuth);
  return l;
}

struct SpecDef {
  std::string id;
  json spec;
};

json base_spec(const std::string& algorithm, int directions, int steps, double depth) {
  json h = {{"algorithm", algorithm}, {"directions", directions}};
  if (algorithm == "march") h["steps"] = steps;
  return {{"quality", "custom"}, {"depth", depth}, {"borders", "wrap"}, {"horizon", h}};
}

json sun_band_scene(double epsilon) {
  return {{"lights", {directional({25, 70}, {90, 270})}}, {"epsilon", epsilon}};
}
json high_sun_scene() {
  return {{"lights", {directional({50, 90})}}};
}
json sun_sky_scene() {
  return {{"lights", {directional(40, 135), json{{"type", "sky"}, {"weight", 0.3}}}}};
}
json bounce_scene() {
  return {{"lights", {directional({0, 90})}},
          {"interreflection", {{"bounces", 1}, {"albedo", 0.6}}}};
}

// The sweep specs every map is baked with (suffix "_march": the same with the march).
// with_bounce: scene 5 too (only where the spec parser accepts interreflection with bounces).
std::vector<SpecDef> specs_for(const std::string& algorithm, int directions, int steps,
                               double depth, bool with_bounce) {
  const json b = base_spec(algorithm, directions, steps, depth);
  auto with = [&](json extra) {
    json s = b;
    for (auto& [k, v] : extra.items()) s[k] = v;
    return s;
  };
  // Scene 4: what the scene picks itself (shadow for the fixed sun, ao for the sky), the normal
  // the shadow map is decoded with (shadow x max(0, L.N)), and shadowed_normal to set beside the
  // no-scene bake's.
  std::vector<SpecDef> specs = {
      {"everything", with({{"outputs", {"shadowed_normal", "ao", "bent_normal", "rnm"}}})},
      {"normal_only", with({{"outputs", {"normal"}}})},
      {"hemisphere", with({{"outputs", {"shadowed_normal"}}})},
      {"sun_band", with({{"scene", sun_band_scene(0.01)}})},
      {"sun_band_eps05", with({{"scene", sun_band_scene(0.05)}})},
      {"high_sun", with({{"scene", high_sun_scene()}})},
      {"sun_sky", with({{"scene", sun_sky_scene()},
                        {"outputs", {"shadowed_normal", "ao", "shadow", "normal"}}})},
      {"sun_sky_noscene", with({{"outputs", {"shadowed_normal", "ao"}}})},
  };
  // Scene 5: the outputs the scene picks (its range: shadowed_normal).
  if (with_bounce) specs.push_back({"bounce", with({{"scene", bounce_scene()}})});
  return specs;
}

// Specs baked for their maps' errors only at the largest sizes (--untimed-from): once, untimed.
bool untimed(const std::string& id) {
  return id == "sun_band_eps05" || id == "sun_sky_noscene";
}

const MapImage* find(const std::vector<MapImage>& maps, const std::string& name) {
  for (const auto& m : maps)
    if (m.name == name) return &m;
  return nullptr;
}

// ---- the lights ---------------------------------------------------------------------------

// A grid uniform in solid angle: nz rows uniform in sin(elevation) over [e0, e1], na azimuths
// uniform over [a0, a0 + span], at cell midpoints (degrees in, unit vectors out).
struct LightSet {
  std::string id;
  std::vector<Vec3> lights;
  std::vector<std::array<double, 2>> angles;  // elevation, azimuth (degrees)
};
LightSet grid(const std::string& id, double e0, double e1, double a0, double span, int nz, int na) {
  LightSet s{id, {}, {}};
  const double z0 = std::sin(e0 * kDeg), z1 = std::sin(e1 * kDeg);
  for (int i = 0; i < nz; ++i)
    for (int j = 0; j < na; ++j) {
      const double e = std::asin(z0 + (i + 0.5) / nz * (z1 - z0));
      const double a = (a0 + (j + 0.5) / na * span) * kDeg;
      s.lights.push_back(hbake::render::light_direction(e, a));
      s.angles.push_back({e / kDeg, a / kDeg});
    }
  return s;
}
bool in_sun_band(const std::array<double, 2>& ea) {
  const double a = std::fmod(ea[1] + 360.0, 360.0);
  return ea[0] >= 25 && ea[0] <= 70 && a >= 90 && a <= 270;
}

// ---- samples ------------------------------------------------------------------------------

std::uint64_t splitmix(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

struct Texel {
  int col, row;
};
std::vector<Texel> sample_texels(int n, int count, std::uint64_t seed) {
  std::vector<Texel> t;
  if (static_cast<long long>(count) >= static_cast<long long>(n) * n) {
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) t.push_back({c, r});
    return t;
  }
  for (int i = 0; i < count; ++i)
    t.push_back({static_cast<int>(splitmix(seed) % static_cast<std::uint64_t>(n)),
                 static_cast<int>(splitmix(seed) % static_cast<std::uint64_t>(n))});
  return t;
}

// A 3-channel map (or 1-channel) at the sample texels.
std::vector<Vec3> take3(const MapImage& m, const std::vector<Texel>& ts) {
  std::vector<Vec3> out;
  for (const Texel& t : ts) {
    const std::size_t i = (static_cast<std::size_t>(t.row) * m.width + t.col) * 3;
    out.push_back({m.pixels[i], m.pixels[i + 1], m.pixels[i + 2]});
  }
  return out;
}
std::vector<double> take1(const MapImage& m, const std::vector<Texel>& ts) {
  std::vector<double> out;
  for (const Texel& t : ts)
    out.push_back(m.pixels[static_cast<std::size_t>(t.row) * m.width + t.col]);
  return out;
}

double dot(const Vec3& a, const Vec3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

double max_abs_diff(const MapImage& a, const MapImage& b) {
  if (a.pixels.size() != b.pixels.size()) return INFINITY;
  double d = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i)
    d = std::max(d, static_cast<double>(std::abs(a.pixels[i] - b.pixels[i])));
  return d;
}

void write_f32(const std::filesystem::path& p, const std::vector<float>& v) {
  std::ofstream o(p, std::ios::binary);
  o.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * 4));
}

template <class F>
void parallel_for(std::size_t n, unsigned threads, F&& f) {
  std::atomic<std::size_t> next{0};
  std::vector<std::jthread> pool;
  for (unsigned t = 0; t < std::max(1u, threads); ++t)
    pool.emplace_back([&] {
      for (std::size_t i; (i = next++) < n;) f(i);
    });
}

struct Run {
  std::vector<double> total, horizon;
  std::map<std::string, std::vector<double>> stages;
  json plan;
  std::uint64_t device_bytes = 0;
  std::string device;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hbake scenes: what each scene runs, costs and gains"};
  std::vector<int> sizes = {1024, 2048};
  // The accuracy set at --depth, and the same noise with four times the relief (name@depth).
  std::vector<std::string> kinds = {"bumps", "noise", "cliffs", "grooves", "spikes"};
  // Maps outside the accuracy set, baked at --extra-sizes only (runtime).
  std::vector<std::string> extra_maps = {"noise@0.2"};
  std::vector<int> extra_sizes = {1024};
  std::vector<std::string> march_maps = {"noise@0.2", "cliffs", "spikes"};
  std::vector<int> march_sizes = {1024};
  int untimed_from = 1024;
  int bounce_max_size = 1024;  // scene 5 (a march per bounce) only up to this size
  int bounce_repeat = -1;      // scene 5's timed bakes (-1: --repeat)
  int repeat = 3, texels = 4096, directions = 32, march_steps = 64, sky_directions = 256;
  int sky_texels = 64, check_texels = 8, sky_check_texels = 2;
  int bounce_texels = 256, bounce_rays = 512;
  int nz = 6, na = 16, render_crop = 256, render_size = 1024;
  double depth = 0.05;
  std::string render_map = "noise@0.2", out_dir = "scenes-out";
  app.add_option("--sizes", sizes, "map sizes (square)")->delimiter(',');
  app.add_option("--maps", kinds, "maps of the accuracy set (name or name@depth)")->delimiter(',');
  app.add_option("--extra-maps", extra_maps, "more maps (name@depth), at --extra-sizes only")
      ->delimiter(',');
  app.add_option("--extra-sizes", extra_sizes, "sizes of the extra maps")->delimiter(',');
  app.add_option("--march-maps", march_maps, "maps also baked with the march")->delimiter(',');
  app.add_option("--march-sizes", march_sizes, "sizes at which those are")->delimiter(',');
  app.add_option("--untimed-from", untimed_from,
                 "from this size on, bake the error-only specs (epsilon 0.05, scene 4's no-scene "
                 "twin) once, untimed");
  app.add_option("--repeat", repeat, "timed bakes per spec (median)");
  app.add_option("--bounce-max-size", bounce_max_size, "largest size scene 5 is baked at");
  app.add_option("--bounce-repeat", bounce_repeat,
                 "timed bakes of scene 5 per map (its rounds come first; default --repeat)");
  app.add_option("--texels", texels, "sampled texels per map for the shading error");
  app.add_option("--directions", directions, "bake directions");
  app.add_option("--march-steps", march_steps, "steps of the march variants");
  app.add_option("--sky-directions", sky_directions, "reference D for the sky's ao truth");
  app.add_option("--sky-texels", sky_texels, "sampled texels for the sky's ao truth");
  app.add_option("--check-texels", check_texels, "texels where the bounded truth is checked");
  app.add_option("--sky-check-texels", sky_check_texels, "texels where the sky truth is checked");
  app.add_option("--bounce-texels", bounce_texels, "sampled texels for scene 5's bounce truth");
  app.add_option("--bounce-rays", bounce_rays, "Monte-Carlo rays per texel of that truth");
  app.add_option("--rows", nz, "light rows (uniform in sin elevation) per light set");
  app.add_option("--azimuths", na, "light azimuths per light set");
  app.add_option("--depth", depth, "height 1.0 = depth x width");
  app.add_option("--render-map", render_map, "map of the render crops");
  app.add_option("--render-size", render_size, "size of the render crops' map");
  app.add_option("--render-crop", render_crop, "crop of the renders (top-left, N x N)");
  app.add_option("--out", out_dir, "output folder");
  CLI11_PARSE(app, argc, argv);
  std::filesystem::create_directories(out_dir);
  const unsigned threads = std::max(1u, std::thread::hardware_concurrency());

  try {
    const auto t_all = Clock::now();
    hbake::Engine engine;
    // The same device with the march's global search bound only (no max-pyramid): specs whose
    // id ends in "_global" bake with it, to measure what the local bound saves.
    hbake::EngineOptions global_only;
    global_only.local_search_bound = false;
    hbake::Engine global_engine("any", global_only);
    auto engine_for = [&](const std::string& id) -> hbake::Engine& {
      return id.size() > 7 && id.compare(id.size() - 7, 7, "_global") == 0 ? global_engine : engine;
    };
    json results = {
        {"machine",
         {{"device", engine.device_info().name},
          {"hardware_concurrency", threads},
          {"pocl_max_pthread_count",
           std::getenv("POCL_MAX_PTHREAD_COUNT") ? std::getenv("POCL_MAX_PTHREAD_COUNT") : ""},
          {"lanes", engine.lanes()},
          {"loadavg_start", loadavg()}}},
        {"settings",
         {{"sizes", sizes},
          {"maps", kinds},
          {"extra_maps", extra_maps},
          {"extra_sizes", extra_sizes},
          {"march_maps", march_maps},
          {"march_sizes", march_sizes},
          {"untimed_from", untimed_from},
          {"bounce_max_size", bounce_max_size},
          {"bounce_repeat", bounce_repeat >= 1 ? std::min(bounce_repeat, repeat) : repeat},
          {"repeat", repeat},
          {"texels", texels},
          {"directions", directions},
          {"march_steps", march_steps},
          {"sky_directions", sky_directions},
          {"sky_texels", sky_texels},
          {"check_texels", check_texels},
          {"sky_check_texels", sky_check_texels},
          {"light_rows", nz},
          {"light_azimuths", na},
          {"depth", depth},
          {"borders", "wrap"}}},
        {"runs", json::array()}};

    // Scene 5: one bounce. The spec parser refuses interreflection with bounces > 0 for now:
    // record its words. Where it accepts it, the scene is baked like the others (one bake on a
    // small map first: a refusal by the engine is recorded the same way, and then not baked).
    bool bounce_bakes = false;
    {
      json s = base_spec("sweep", directions, march_steps, depth);
      s["scene"] = bounce_scene();
      json r = {{"spec", s}};
      try {
        const hbake::BakeSpec parsed = hbake::parse_spec(s);
        r["accepted"] = true;
        const HeightField f = hbake::bench::sample_map(64, [&](double u, double v) {
          return hbake::bench::accuracy_map_value("spikes", u, v);
        });
        try {
          const hbake::BakeOutput out = engine.bake(f, parsed);
          r["plan"] = out.plan;
          bounce_bakes = true;
        } catch (const hbake::Error& e) {
          r["bake_error"] = {{"code", hbake::error_code_name(e.code())},
                             {"field", e.field()},
                             {"message", e.what()}};
        }
      } catch (const hbake::Error& e) {
        r["accepted"] = false;
        r["code"] = hbake::error_code_name(e.code());
        r["field"] = e.field();
        r["message"] = e.what();
      }
      r["baked"] = bounce_bakes;
      results["bounce"] = r;
      std::cerr << "scenes: bounce spec " << r.dump() << "\n";
    }

    // The specs, per depth (a map may carry its own: "noise@0.2").
    struct SpecSet {
      std::vector<SpecDef> sweep, march;
      std::map<std::string, hbake::BakeSpec> parsed;
    };
    std::map<double, SpecSet> spec_sets;
    auto specs_at = [&](double d) -> const SpecSet& {
      auto it = spec_sets.find(d);
      if (it != spec_sets.end()) return it->second;
      SpecSet set;
      set.sweep = specs_for("sweep", directions, march_steps, d, bounce_bakes);
      for (const SpecDef& sd : specs_for("march", directions, march_steps, d, false))
        if (sd.id == "hemisphere" || sd.id == "sun_band" || sd.id == "high_sun") {
          set.march.push_back({sd.id + "_march", sd.spec});
          if (sd.id == "sun_band") set.march.push_back({sd.id + "_march_global", sd.spec});
        }
      for (const auto* list : {&set.sweep, &set.march})
        for (const SpecDef& sd : *list) set.parsed.emplace(sd.id, hbake::parse_spec(sd.spec));
      return spec_sets.emplace(d, std::move(set)).first->second;
    };
    {
      json specs_json = json::object();
      const SpecSet& set = specs_at(depth);
      for (const auto* list : {&set.sweep, &set.march})
        for (const SpecDef& sd : *list) specs_json[sd.id] = sd.spec;
      results["specs"] = specs_json;
    }

    // The light sets.
    const LightSet hemi = grid("hemisphere", 0, 90, 0, 360, nz, na);
    const LightSet band = grid("sun_band", 25, 70, 90, 180, nz, na);
    const LightSet high = grid("high_sun", 50, 90, 0, 360, nz, na);
    // Scene 4's fixed sun, as the spec parsed it (sun_radius: the spec's default, 0.27 degrees):
    // its truth is the fraction of that disk above the exact horizon (see below).
    const hbake::DirectionalLight sun =
        *specs_at(depth).parsed.at("sun_sky").scene->fixed_lights()[0];
    const Vec3 sun_dir = hbake::render::light_direction(sun.elevation0, sun.azimuth0);
    std::vector<std::size_t> outside;  // hemisphere lights outside the sun band
    for (std::size_t i = 0; i < hemi.lights.size(); ++i)
      if (!in_sun_band(hemi.angles[i])) outside.push_back(i);
    const std::vector<const LightSet*> sets = {&hemi, &band, &high};
    results["light_sets"] = {
        {"hemisphere",
         {{"lights", hemi.lights.size()}, {"domain", "elevation 0-90, azimuth 0-360"}}},
        {"sun_band",
         {{"lights", band.lights.size()}, {"domain", "elevation 25-70, azimuth 90-270"}}},
        {"sun_band_outside",
         {{"lights", outside.size()},
          {"domain", "the hemisphere set's lights outside the sun band"}}},
        {"high_sun",
         {{"lights", high.lights.size()}, {"domain", "elevation 50-90, azimuth 0-360"}}},
        {"fixed_sun",
         {{"lights", 1},
          {"elevation", sun.elevation0 / kDeg},
          {"azimuth", sun.azimuth0 / kDeg},
          {"sun_radius", sun.sun_radius / kDeg},
          {"domain", "the fixed sun: the fraction of its disk above the exact horizon"}}}};

    // The march's kernels (size-independent): built once on a small map.
    {
      const HeightField f = hbake::bench::sample_map(
          64, [&](double u, double v) { return hbake::bench::accuracy_map_value("spikes", u, v); });
      for (const SpecDef& sd : specs_at(depth).march)
        engine_for(sd.id).bake(f, specs_at(depth).parsed.at(sd.id));
    }
    for (int n : sizes) {
      // Warm-up: every spec once at this size (the sweep's kernels are built per map size and
      // cached per device), on the spikes map, whose slopes reach every scene's lights, so that
      // no plan skips the kernels; not timed.
      {
        const auto t0 = Clock::now();
        const HeightField f = hbake::bench::sample_map(n, [&](double u, double v) {
          return hbake::bench::accuracy_map_value("spikes", u, v);
        });
        // The sweep's timed specs only: the march's kernels do not depend on the size.
        for (const SpecDef& sd : specs_at(depth).sweep)
          if (!(n >= untimed_from && untimed(sd.id)) && (sd.id != "bounce" || n <= bounce_max_size))
            engine_for(sd.id).bake(f, specs_at(depth).parsed.at(sd.id));
        results["warmup_s"][std::to_string(n)] = since(t0);
        std::cerr << "scenes: " << n << "² warm-up " << since(t0) << " s\n";
      }
      std::vector<std::string> entries = kinds;
      if (std::find(extra_sizes.begin(), extra_sizes.end(), n) != extra_sizes.end())
        entries.insert(entries.end(), extra_maps.begin(), extra_maps.end());
      for (const std::string& entry : entries) {
        const auto t_map = Clock::now();
        // "kind" or "kind@depth".
        const std::string kind = entry.substr(0, entry.find('@'));
        const double map_depth = entry.find('@') == std::string::npos
                                     ? depth
                                     : std::stod(entry.substr(entry.find('@') + 1));
        const SpecSet& set = specs_at(map_depth);
        const HeightField f = hbake::bench::sample_map(
            n, [&](double u, double v) { return hbake::bench::accuracy_map_value(kind, u, v); });
        const hbake::SurfaceFacts facts = hbake::surface_facts(f, map_depth, hbake::Borders::wrap);
        const std::vector<Texel> ts = sample_texels(n, texels, 0x5ce7e5ull + n);
        const bool with_march =
            std::find(march_maps.begin(), march_maps.end(), entry) != march_maps.end() &&
            std::find(march_sizes.begin(), march_sizes.end(), n) != march_sizes.end();
        std::vector<const SpecDef*> todo;
        for (const SpecDef& sd : set.sweep)
          if (sd.id != "bounce" || n <= bounce_max_size) todo.push_back(&sd);
        if (with_march)
          for (const SpecDef& sd : set.march) todo.push_back(&sd);

        // Timed bakes, rounds interleaved. Round 0 keeps what the errors and checks need.
        std::map<std::string, Run> runs;
        std::map<std::string, std::vector<Vec3>> c_samples;
        std::map<std::string, std::vector<Vec3>> normal_by_id;
        std::map<std::string, std::vector<double>> ao_samples;
        std::vector<double> shadow_samples;    // scene 4's shadow map (one channel: its one sun)
        std::map<std::string, MapImage> keep;  // whole maps for the identity checks / renders
        const bool renders = entry == render_map && n == render_size;
        for (int round = 0; round < repeat; ++round)
          for (const SpecDef* s : todo) {
            if (round > 0 && n >= untimed_from && untimed(s->id)) continue;
            if (s->id == "bounce" && bounce_repeat >= 1 && round >= bounce_repeat) continue;
            const auto t0 = Clock::now();
            hbake::BakeOutput out = engine_for(s->id).bake(f, set.parsed.at(s->id));
            const double t = since(t0);
            Run& r = runs[s->id];
            r.total.push_back(t);
            double hi = 0.0;
            for (const auto& st : out.stages) {
              r.stages[st.stage].push_back(st.seconds);
              if (st.stage == "horizon_integrate") hi = st.seconds;
            }
            r.horizon.push_back(hi);
            if (round > 0) continue;
            r.plan = out.plan;
            r.device_bytes = out.device_bytes;
            r.device = out.device_name;
            if (const MapImage* c = find(out.maps, "shadowed_normal"))
              c_samples[s->id] = take3(*c, ts);
            if (const MapImage* a = find(out.maps, "ao")) ao_samples[s->id] = take1(*a, ts);
            if (const MapImage* nm = find(out.maps, "normal")) normal_by_id[s->id] = take3(*nm, ts);
            if (const MapImage* sh = find(out.maps, "shadow")) shadow_samples = take1(*sh, ts);
            const std::vector<std::string> kept = {"everything",  "hemisphere", "sun_band",
                                                   "high_sun",    "sun_sky",    "sun_sky_noscene",
                                                   "normal_only", "bounce"};
            if (std::find(kept.begin(), kept.end(), s->id) != kept.end())
              for (auto& m : out.maps) keep[s->id + "/" + m.name] = std::move(m);
          }

        // Identity checks on whole maps (max |difference| over every texel and channel).
        json checks = json::object();
        auto check = [&](const std::string& name, const std::string& a, const std::string& b) {
          if (keep.count(a) && keep.count(b)) checks[name] = max_abs_diff(keep.at(a), keep.at(b));
        };
        check("hemisphere_c_vs_everything_c", "hemisphere/shadowed_normal",
              "everything/shadowed_normal");
        check("sun_sky_c_vs_noscene_c", "sun_sky/shadowed_normal",
              "sun_sky_noscene/shadowed_normal");
        check("sun_sky_ao_vs_noscene_ao", "sun_sky/ao", "sun_sky_noscene/ao");
        check("sun_sky_ao_vs_everything_ao", "sun_sky/ao", "everything/ao");
        check("sun_sky_normal_vs_normal_only", "sun_sky/normal", "normal_only/normal");
        check("high_sun_c_vs_normal", "high_sun/shadowed_normal", "normal_only/normal");
        check("sun_band_c_vs_normal", "sun_band/shadowed_normal", "normal_only/normal");
        const double t_bakes = since(t_map);
        std::cerr << "scenes: " << n << "² " << entry << " bakes " << t_bakes << " s, load "
                  << loadavg() << "\n";

        // Ground truth at the sample texels: every light of every set, and the sky's ao.
        // V(L) from the reference's exact horizon at L's azimuth (render::ground_truth_texel),
        // searched out to R = (H_max - H_min) / tan(elevation) + 1 texels: farther than that no
        // point can rise above the light (METHOD 9's bound), so V is exact (checked below
        // against the unlimited search on --check-texels texels).
        const auto t_truth = Clock::now();
        hbake::reference::Options opt;
        opt.borders = hbake::Borders::wrap;
        opt.depth = map_depth;
        opt.directions = sky_directions;
        const hbake::reference::PreparedMap prepared(f, opt);
        const auto [lo_it, hi_it] = std::minmax_element(f.values.begin(), f.values.end());
        const double relief = (static_cast<double>(*hi_it) - *lo_it) * map_depth * n;
        auto radius_for = [&](const Vec3& l) {
          const double horizontal = std::hypot(l[0], l[1]);
          return horizontal > 0 ? relief * horizontal / l[2] + 1.0 : 1.0;
        };
        auto bounded_map = [&](double r) {
          hbake::reference::Options o = opt;
          o.max_distance = r;
          return std::make_unique<hbake::reference::PreparedMap>(f, o);
        };
        // Lights grouped by radius (one prepared map at a time: 32 MB each at 2048²).
        std::map<double, std::vector<std::pair<std::size_t, std::size_t>>> by_radius;
        for (std::size_t si = 0; si < sets.size(); ++si)
          for (std::size_t li = 0; li < sets[si]->lights.size(); ++li)
            by_radius[radius_for(sets[si]->lights[li])].push_back({si, li});
        std::vector<std::vector<std::vector<double>>> truth(sets.size());  // [set][light][texel]
        for (std::size_t si = 0; si < sets.size(); ++si)
          truth[si].assign(sets[si]->lights.size(), std::vector<double>(ts.size()));
        for (const auto& [r, group] : by_radius) {
          const auto bm = bounded_map(r);
          const auto& lights = group;  // a lambda may not capture a structured binding (clang)
          parallel_for(ts.size(), threads, [&](std::size_t k) {
            for (const auto& [si, li] : lights)
              truth[si][li][k] = hbake::render::ground_truth_texel(*bm, ts[k].col, ts[k].row,
                                                                   sets[si]->lights[li]);
          });
        }
        // Scene 4's sun: the fraction of its disk (centre at its elevation, radius sun_radius)
        // above the reference's exact horizon toward its azimuth, by the formula the shadow map
        // bakes (disk_visible_fraction), searched out to the bound of the disk's lowest edge
        // (farther, nothing rises above any of the disk); the point sun (radius 0) from the same
        // horizon. The truth of its shading: that fraction x max(0, L.N), L the disk's centre.
        const double sun_low = std::max(1e-6, sun.elevation0 - sun.sun_radius);
        std::vector<double> sun_vis(ts.size()), sun_point(ts.size()), sun_truth(ts.size());
        auto sun_horizon = [&](const hbake::reference::PreparedMap& m, const Texel& t) {
          return std::atan(hbake::reference::horizon_slope(m, t.col, t.row, sun.azimuth0));
        };
        {
          const auto bm =
              bounded_map(radius_for(hbake::render::light_direction(sun_low, sun.azimuth0)));
          parallel_for(ts.size(), threads, [&](std::size_t k) {
            const double h = sun_horizon(*bm, ts[k]);
            sun_vis[k] = hbake::disk_visible_fraction(sun.elevation0, sun.sun_radius, h);
            sun_point[k] = hbake::disk_visible_fraction(sun.elevation0, 0.0, h);
            const Vec3 nn = hbake::reference::normal_at(prepared, ts[k].col, ts[k].row);
            sun_truth[k] = sun_vis[k] * std::max(0.0, dot(sun_dir, nn));
          });
        }
        const double t_lights = since(t_truth);
        // The bound against the unlimited search, every light, the first --check-texels texels.
        const auto t_check = Clock::now();
        const std::size_t n_check =
            std::min<std::size_t>(static_cast<std::size_t>(check_texels), ts.size());
        std::atomic<long long> mismatches{0};
        parallel_for(n_check, threads, [&](std::size_t k) {
          for (std::size_t si = 0; si < sets.size(); ++si)
            for (std::size_t li = 0; li < sets[si]->lights.size(); ++li)
              if (hbake::render::ground_truth_texel(prepared, ts[k].col, ts[k].row,
                                                    sets[si]->lights[li]) != truth[si][li][k])
                ++mismatches;
        });
        checks["truth_bounded_vs_unlimited_mismatches"] = mismatches.load();
        checks["truth_checked_pairs"] =
            n_check * (hemi.lights.size() + band.lights.size() + high.lights.size());
        {
          std::vector<double> d(n_check);
          parallel_for(n_check, threads, [&](std::size_t k) {
            d[k] = std::abs(hbake::disk_visible_fraction(sun.elevation0, sun.sun_radius,
                                                         sun_horizon(prepared, ts[k])) -
                            sun_vis[k]);
          });
          checks["sun_truth_bounded_vs_unlimited_max"] =
              d.empty() ? 0.0 : *std::max_element(d.begin(), d.end());
        }
        const double t_check_s = since(t_check);
        // The sky's truth: the reference's ao (D = --sky-directions, exact horizons) at the first
        // --sky-texels sample texels, searched out to 256 x the relief: a horizon beyond that has
        // a slope under 1/256, so the ao can miss at most about (2/pi) |N_xy| / 256 < 0.0025.
        // Checked against the unlimited search on the first --sky-check-texels of them.
        const auto t_sky = Clock::now();
        const std::size_t n_sky =
            std::min<std::size_t>(static_cast<std::size_t>(sky_texels), ts.size());
        std::vector<double> ao_truth(n_sky);
        {
          const auto sky_map = bounded_map(256.0 * relief + 1.0);
          parallel_for(n_sky, threads, [&](std::size_t k) {
            ao_truth[k] = hbake::reference::bake_texel(*sky_map, ts[k].col, ts[k].row).ao;
          });
        }
        {
          const std::size_t n_sc =
              std::min<std::size_t>(static_cast<std::size_t>(sky_check_texels), n_sky);
          std::vector<double> d(n_sc);
          parallel_for(n_sc, threads, [&](std::size_t k) {
            d[k] = std::abs(hbake::reference::bake_texel(prepared, ts[k].col, ts[k].row).ao -
                            ao_truth[k]);
          });
          checks["sky_truth_bounded_vs_unlimited_max"] =
              d.empty() ? 0.0 : *std::max_element(d.begin(), d.end());
          checks["sky_truth_checked_texels"] = n_sc;
        }
        const double t_sky_s = since(t_sky);

        // RMS shading errors: [light set][bake] over the set's lights x the sample texels.
        auto rms_over = [&](const std::vector<Vec3>& c, std::size_t si,
                            const std::vector<std::size_t>* subset) {
          double sq = 0;
          std::size_t cnt = 0;
          const auto& L = sets[si]->lights;
          auto one = [&](std::size_t li) {
            for (std::size_t k = 0; k < c.size(); ++k) {
              const double e = std::max(0.0, dot(L[li], c[k])) - truth[si][li][k];
              sq += e * e;
              ++cnt;
            }
          };
          if (subset)
            for (std::size_t li : *subset) one(li);
          else
            for (std::size_t li = 0; li < L.size(); ++li) one(li);
          return cnt ? std::sqrt(sq / cnt) : 0.0;
        };
        // The bakes' c (scene 5's bounce left out: no light set's truth has its bounce light).
        std::map<std::string, std::vector<Vec3>> vecs = c_samples;
        vecs.erase("bounce");
        const std::vector<Vec3>* classic =
            normal_by_id.count("normal_only") ? &normal_by_id.at("normal_only") : nullptr;
        if (classic) vecs["classic_normal"] = *classic;
        // The fixed sun's shading error over the sample texels: shade(k) - sun_truth[k].
        auto rms_sun = [&](auto shade) {
          double sq = 0;
          for (std::size_t k = 0; k < ts.size(); ++k) {
            const double e = shade(k) - sun_truth[k];
            sq += e * e;
          }
          return ts.empty() ? 0.0 : std::sqrt(sq / static_cast<double>(ts.size()));
        };
        json errors = json::object();
        for (const auto& [id, cv] : vecs) {
          const std::vector<Vec3>& c = cv;  // captured below (not a structured binding)
          errors["hemisphere"][id] = rms_over(c, 0, nullptr);
          errors["sun_band"][id] = rms_over(c, 1, nullptr);
          errors["sun_band_outside"][id] = rms_over(c, 0, &outside);
          errors["high_sun"][id] = rms_over(c, 2, nullptr);
          errors["fixed_sun"][id] =
              rms_sun([&](std::size_t k) { return std::max(0.0, dot(sun_dir, c[k])); });
        }
        // Scene 4's shadow map: its values s against the disk's visible fraction (every sample
        // texel, facing the sun or not), and its shading s max(0, L.N) with the same bake's normal.
        const std::vector<Vec3>* sun_normal =
            normal_by_id.count("sun_sky") ? &normal_by_id.at("sun_sky") : nullptr;
        auto shadow_shade = [&](std::size_t k) {
          return shadow_samples[k] * std::max(0.0, dot(sun_dir, (*sun_normal)[k]));
        };
        if (!shadow_samples.empty() && sun_normal) {
          double sq = 0, sq_point = 0, sum = 0, worst = 0;
          std::size_t flipped = 0, partial = 0;
          for (std::size_t k = 0; k < ts.size(); ++k) {
            const double e = shadow_samples[k] - sun_vis[k];
            sq += e * e;
            sum += e;
            worst = std::max(worst, std::abs(e));
            flipped += std::abs(e) > 0.5;
            partial += sun_vis[k] > 0.0 && sun_vis[k] < 1.0;
            const double ep = shadow_samples[k] - sun_point[k];
            sq_point += ep * ep;
          }
          const double cnt = static_cast<double>(std::max<std::size_t>(1, ts.size()));
          errors["shadow_map"] = {{"rms", std::sqrt(sq / cnt)},
                                  {"max_abs", worst},
                                  {"mean", sum / cnt},
                                  {"flipped_fraction", static_cast<double>(flipped) / cnt},
                                  {"truth_partial_fraction", static_cast<double>(partial) / cnt},
                                  {"rms_vs_point_sun", std::sqrt(sq_point / cnt)},
                                  {"texels", ts.size()}};
          errors["fixed_sun"]["shadow_map"] = rms_sun(shadow_shade);
        }
        // The sky (weight 0.3): its shading is 0.3 ao (the baked ao; the truth: the reference's
        // ao, cosine-weighted visibility); the scene's whole shading is the sun's term plus it:
        // max(0, L.c) for each bake with ao, and for scene 4's bake also s max(0, L.N).
        auto sky_errors = [&](const std::string& id, const std::vector<double>& ao,
                              auto sun_shade) {
          double sq = 0, sq_all = 0;
          for (std::size_t k = 0; k < n_sky; ++k) {
            const double e = 0.3 * (ao[k] - ao_truth[k]);
            sq += e * e;
            const double sun_e = sun_shade(k) - sun_truth[k];
            sq_all += (sun_e + e) * (sun_e + e);
          }
          errors["sky"][id] = n_sky ? std::sqrt(sq / static_cast<double>(n_sky)) : 0.0;
          errors["sun_sky"][id] = n_sky ? std::sqrt(sq_all / static_cast<double>(n_sky)) : 0.0;
        };
        for (const auto& [id, ao] : ao_samples) {
          const std::vector<Vec3>& c = c_samples.at(id);
          sky_errors(id, ao, [&](std::size_t k) { return std::max(0.0, dot(sun_dir, c[k])); });
        }
        if (!shadow_samples.empty() && sun_normal && ao_samples.count("sun_sky"))
          sky_errors("shadow_map", ao_samples.at("sun_sky"), shadow_shade);
        // The classic normal map under the sun + sky: max(0, L.N) + 0.3 (no occlusion at all).
        if (classic)
          sky_errors("classic_normal", std::vector<double>(n_sky, 1.0),
                     [&](std::size_t k) { return std::max(0.0, dot(sun_dir, (*classic)[k])); });
        // Scene 5: what the bounce adds to c, |c_bounce - c_no_bounce| over the sample texels,
        // c_no_bounce from scene 1's bake (the same scene without interreflection is the seed's
        // projection bit for bit, METHOD 9).
        if (c_samples.count("bounce") && c_samples.count("hemisphere")) {
          const std::vector<Vec3>& cb = c_samples.at("bounce");
          const std::vector<Vec3>& ch = c_samples.at("hemisphere");
          double sum = 0, worst = 0;
          for (std::size_t k = 0; k < cb.size(); ++k) {
            const Vec3 d = {cb[k][0] - ch[k][0], cb[k][1] - ch[k][1], cb[k][2] - ch[k][2]};
            const double len = std::sqrt(dot(d, d));
            sum += len;
            worst = std::max(worst, len);
          }
          errors["bounce_effect"] = {
              {"mean", cb.empty() ? 0.0 : sum / static_cast<double>(cb.size())},
              {"max", worst},
              {"texels", cb.size()}};
        }
        // Scene 5's truth: the hemisphere's lights with one bounce at albedo 0.6, on the first
        // --bounce-texels sample texels. The direct term is the grid's truth above; the bounce
        // term (rho / pi) int_occluded direct(q(omega), L) (omega . N) d omega by Monte Carlo
        // (monte_carlo::trace_hits: --bounce-rays cosine-distributed rays from p, q each blocked
        // ray's exact first hit on the bilinear surface, no horizons), direct(q, L) = V(q, L)
        // max(0, L . N_q) bilinearly interpolated from the exact truth at q's four texels
        // (render::ground_truth_texel, searched out to the bound of the lowest light).
        if (c_samples.count("bounce")) {
          const auto t_b = Clock::now();
          const double rho = 0.6;
          const std::size_t n_b =
              std::min<std::size_t>(static_cast<std::size_t>(bounce_texels), ts.size());
          const std::vector<Vec3>& L = hemi.lights;
          double r_max = 0;
          for (const Vec3& l : L) r_max = std::max(r_max, radius_for(l));
          const auto bm = bounded_map(r_max);
          std::vector<std::vector<std::array<double, 2>>> hits(n_b);
          hbake::reference::Options mc = opt;
          mc.max_distance.reset();
          parallel_for(n_b, threads, [&](std::size_t k) {
            hbake::monte_carlo::trace_hits(f, mc, ts[k].col, ts[k].row, bounce_rays, 0x5ce5e + k,
                                           [&](double qx, double qy) {
                                             hits[k].push_back({qx, qy});
                                           });
          });
          auto wrapped = [n](long long i) { return static_cast<int>(((i % n) + n) % n); };
          std::unordered_map<long long, std::size_t> slot;
          std::vector<Texel> needed;
          for (const auto& hk : hits)
            for (const auto& q : hk)
              for (int dy = 0; dy < 2; ++dy)
                for (int dx = 0; dx < 2; ++dx) {
                  const int c = wrapped(static_cast<long long>(std::floor(q[0])) + dx);
                  const int r = wrapped(static_cast<long long>(std::floor(q[1])) + dy);
                  if (slot.emplace(static_cast<long long>(r) * n + c, needed.size()).second)
                    needed.push_back({c, r});
                }
          // One horizon search per azimuth of the grid serves its rows: V = L_z > slope |L_xy|,
          // ground_truth_texel's test, with the search of the grid's lowest light.
          std::map<double, std::vector<std::size_t>> by_azimuth;
          for (std::size_t li = 0; li < L.size(); ++li)
            by_azimuth[hemi.angles[li][1]].push_back(li);
          std::vector<float> direct(needed.size() * L.size());
          parallel_for(needed.size(), threads, [&](std::size_t i) {
            const Texel t = needed[i];
            const Vec3 nn = hbake::reference::normal_at(prepared, t.col, t.row);
            for (const auto& group : by_azimuth) {
              const double slope =
                  hbake::reference::horizon_slope(*bm, t.col, t.row, group.first * kDeg);
              for (std::size_t li : group.second) {
                const double lambert = std::max(0.0, dot(L[li], nn));
                const bool seen = L[li][2] > slope * std::hypot(L[li][0], L[li][1]);
                direct[i * L.size() + li] = static_cast<float>(seen ? lambert : 0.0);
              }
            }
          });
          // That against ground_truth_texel with the unlimited search, every light, on the first
          // --check-texels hit texels.
          std::atomic<long long> direct_mismatch{0};
          const std::size_t n_dc =
              std::min<std::size_t>(static_cast<std::size_t>(check_texels), needed.size());
          parallel_for(n_dc, threads, [&](std::size_t i) {
            for (std::size_t li = 0; li < L.size(); ++li)
              if (static_cast<float>(hbake::render::ground_truth_texel(
                      prepared, needed[i].col, needed[i].row, L[li])) != direct[i * L.size() + li])
                ++direct_mismatch;
          });
          checks["bounce_direct_vs_unlimited_mismatches"] = direct_mismatch.load();
          checks["bounce_direct_checked_pairs"] = n_dc * L.size();
          // bounce[li][k] and its standard error over the rays.
          std::vector<std::vector<double>> bounce(L.size(), std::vector<double>(n_b));
          std::vector<std::vector<double>> bounce_se(L.size(), std::vector<double>(n_b));
          parallel_for(n_b, threads, [&](std::size_t k) {
            std::vector<double> sum(L.size()), sq(L.size());
            for (const auto& q : hits[k]) {
              const double x0 = std::floor(q[0]), y0 = std::floor(q[1]);
              const double fx = q[0] - x0, fy = q[1] - y0;
              std::size_t at[4];
              double w[4];
              for (int j = 0; j < 4; ++j) {
                const int dx = j & 1, dy = j >> 1;
                const int c = wrapped(static_cast<long long>(x0) + dx);
                const int r = wrapped(static_cast<long long>(y0) + dy);
                at[j] = slot.at(static_cast<long long>(r) * n + c) * L.size();
                w[j] = (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy);
              }
              for (std::size_t li = 0; li < L.size(); ++li) {
                double v = 0;
                for (int j = 0; j < 4; ++j) v += w[j] * direct[at[j] + li];
                v *= rho;
                sum[li] += v;
                sq[li] += v * v;
              }
            }
            const double m = bounce_rays;
            for (std::size_t li = 0; li < L.size(); ++li) {
              const double mean = sum[li] / m;
              bounce[li][k] = mean;
              bounce_se[li][k] = std::sqrt(std::max(0.0, (sq[li] - m * mean * mean) / (m - 1)) / m);
            }
          });
          double se_sq = 0, b_sum = 0, b_sq = 0;
          const double pairs = static_cast<double>(L.size() * std::max<std::size_t>(1, n_b));
          for (std::size_t li = 0; li < L.size(); ++li)
            for (std::size_t k = 0; k < n_b; ++k) {
              se_sq += bounce_se[li][k] * bounce_se[li][k];
              b_sum += bounce[li][k];
              b_sq += bounce[li][k] * bounce[li][k];
            }
          // RMS of max(0, L.c) - truth over the hemisphere's lights x those texels, with and
          // without the bounce in the truth.
          auto rms5 = [&](const std::vector<Vec3>& c, bool with_bounce) {
            double sq_e = 0;
            for (std::size_t li = 0; li < L.size(); ++li)
              for (std::size_t k = 0; k < n_b; ++k) {
                const double t = truth[0][li][k] + (with_bounce ? bounce[li][k] : 0.0);
                const double e = std::max(0.0, dot(L[li], c[k])) - t;
                sq_e += e * e;
              }
            return std::sqrt(sq_e / pairs);
          };
          json b5 = json::object();
          for (const auto& [id, cv] : c_samples)
            if (id == "bounce" || id == "hemisphere") {
              b5["with_bounce"][id] = rms5(cv, true);
              b5["direct_only"][id] = rms5(cv, false);
            }
          if (classic) {
            b5["with_bounce"]["classic_normal"] = rms5(*classic, true);
            b5["direct_only"]["classic_normal"] = rms5(*classic, false);
          }
          b5["texels"] = n_b;
          b5["rays"] = bounce_rays;
          b5["albedo"] = rho;
          b5["lights"] = L.size();
          b5["bounce_mean"] = b_sum / pairs;
          b5["bounce_rms"] = std::sqrt(b_sq / pairs);
          b5["truth_stderr_rms"] = std::sqrt(se_sq / pairs);
          b5["hit_texels"] = needed.size();
          b5["seconds"] = since(t_b);
          errors["bounce_scene"] = b5;
          std::cerr << "scenes: " << n << "² " << entry << " bounce truth " << b5.dump() << "\n";
        }
        // Share of (light, texel) pairs in shadow, per set: how much the set's lights see shadow.
        json shadowed = json::object();
        for (std::size_t si = 0; si < sets.size(); ++si) {
          std::size_t dark = 0, total = 0;
          for (std::size_t li = 0; li < sets[si]->lights.size(); ++li)
            for (std::size_t k = 0; k < ts.size(); ++k) {
              const Vec3 nn = hbake::reference::normal_at(prepared, ts[k].col, ts[k].row);
              if (dot(sets[si]->lights[li], nn) > 0 && truth[si][li][k] == 0.0) ++dark;
              ++total;
            }
          shadowed[sets[si]->id] = static_cast<double>(dark) / static_cast<double>(total);
        }
        // The fixed sun: facing it and none of its disk seen; and the texels that see part of it.
        {
          std::size_t dark = 0, partial = 0;
          for (std::size_t k = 0; k < ts.size(); ++k) {
            const Vec3 nn = hbake::reference::normal_at(prepared, ts[k].col, ts[k].row);
            dark += dot(sun_dir, nn) > 0 && sun_vis[k] == 0.0;
            partial += sun_vis[k] > 0.0 && sun_vis[k] < 1.0;
          }
          const double cnt = static_cast<double>(std::max<std::size_t>(1, ts.size()));
          shadowed["fixed_sun"] = static_cast<double>(dark) / cnt;
          shadowed["fixed_sun_partial"] = static_cast<double>(partial) / cnt;
        }

        // Render crops for the picture: one in-band light, truth and three bakes.
        if (renders) {
          const Vec3 l = hbake::render::light_direction(35 * kDeg, 200 * kDeg);
          const auto bm = bounded_map(radius_for(l));
          const int m = std::min(render_crop, n);
          std::vector<float> t(static_cast<std::size_t>(m) * m);
          parallel_for(static_cast<std::size_t>(m), threads, [&](std::size_t r) {
            for (int c = 0; c < m; ++c)
              t[r * m + c] = static_cast<float>(
                  hbake::render::ground_truth_texel(*bm, c, static_cast<int>(r), l));
          });
          const std::filesystem::path dir(out_dir);
          write_f32(dir / "render_ground_truth.f32", t);
          write_f32(dir / "render_height.f32", [&] {
            std::vector<float> h(static_cast<std::size_t>(m) * m);
            for (int r = 0; r < m; ++r)
              for (int c = 0; c < m; ++c) h[static_cast<std::size_t>(r) * m + c] = f.at(c, r);
            return h;
          }());
          for (const auto& [name, src] :
               {std::pair<std::string, std::string>{"classic_normal", "normal_only/normal"},
                {"hemisphere", "hemisphere/shadowed_normal"},
                {"sun_band", "sun_band/shadowed_normal"}}) {
            const MapImage& img = keep.at(src);
            std::vector<float> s(static_cast<std::size_t>(m) * m);
            for (int r = 0; r < m; ++r)
              for (int c = 0; c < m; ++c) {
                const std::size_t i = (static_cast<std::size_t>(r) * n + c) * 3;
                s[static_cast<std::size_t>(r) * m + c] = static_cast<float>(std::max(
                    0.0,
                    l[0] * img.pixels[i] + l[1] * img.pixels[i + 1] + l[2] * img.pixels[i + 2]));
              }
            write_f32(dir / ("render_" + name + ".f32"), s);
          }
          results["render"] = {
              {"map", entry}, {"size", n}, {"crop", m}, {"elevation", 35}, {"azimuth", 200}};
        }

        json bakes = json::object();
        for (const auto& [id, r] : runs) {
          const bool timed = !(n >= untimed_from && untimed(id));
          json stages = json::object();
          for (const auto& [name, v] : r.stages) stages[name] = median(v);
          bakes[id] = {{"timed", timed},
                       {"total_s", r.total},
                       {"median_s", median(r.total)},
                       {"horizon_integrate_s", r.horizon},
                       {"median_horizon_integrate_s", median(r.horizon)},
                       {"stage_median_s", stages},
                       {"build_max_s", r.stages.count("build")
                                           ? *std::max_element(r.stages.at("build").begin(),
                                                               r.stages.at("build").end())
                                           : 0.0},
                       {"device_bytes", r.device_bytes},
                       {"device", r.device},
                       {"plan", r.plan}};
        }
        json row = {{"size", n},
                    {"map", entry},
                    {"kind", kind},
                    {"depth", map_depth},
                    {"relief_texels", relief},
                    {"sky_texels", n_sky},
                    {"max_slope", facts.max_slope},
                    {"texels", ts.size()},
                    {"bakes", bakes},
                    {"errors", errors},
                    {"shadowed_fraction", shadowed},
                    {"checks", checks},
                    {"seconds",
                     {{"bakes", t_bakes},
                      {"truth_lights", t_lights},
                      {"truth_check", t_check_s},
                      {"truth_sky", t_sky_s}}},
                    {"loadavg", loadavg()}};
        results["runs"].push_back(row);
        std::cerr << "scenes: " << n << "² " << entry << " truth " << t_lights << " s + sky "
                  << t_sky_s << " s; in-band rms hemisphere "
                  << errors["sun_band"].value("hemisphere", 0.0) << " sun_band "
                  << errors["sun_band"].value("sun_band", 0.0) << "; shadow map rms "
                  << (errors.contains("shadow_map") ? errors["shadow_map"].value("rms", 0.0) : -1.0)
                  << "\n";
        // Flush as we go: a long run leaves what it has.
        std::ofstream(std::filesystem::path(out_dir) / "results.json") << results.dump(1) << "\n";
      }
    }
    results["machine"]["loadavg_end"] = loadavg();
    results["seconds"] = since(t_all);
    std::ofstream(std::filesystem::path(out_dir) / "results.json") << results.dump(1) << "\n";
    std::cerr << "scenes: wrote " << out_dir << "/results.json in " << since(t_all) << " s\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hbake_scenes: error: " << e.what() << "\n";
    return 1;
  }
}
