// Accuracy and time of every horizon setting (bench/accuracy.sh renders docs/accuracy.md).
// A procedural map set (smooth bumps, multi-octave noise, sharp cliffs, narrow grooves, single
// spikes; each with wrap and clamp borders) is baked with each setting of a grid (algorithm x
// directions x march steps x radius) and compared with the reference (CPU, double precision,
// exact horizons, D = 1024, METHOD 6). Errors are measured at --error-size, times (median of
// --repeat runs after a warm-up) at --time-size on the noise map with wrap borders. The cost
// model's estimate is printed beside each measured time, and a few settings are also timed
// at larger sizes to check the model where it extrapolates. One JSON object per line.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <vector>

#include "bake/cost_model.hpp"
#include "bake/engine.hpp"
#include "bake/planner.hpp"
#include "bake/reference.hpp"
#include "bake/spec.hpp"
#include "procedural.hpp"

namespace {

using hbake::HeightField;
constexpr double kPi = std::numbers::pi;

// The map set: bench/procedural.hpp (shared with bench/scenes.cpp).
double map_value(const std::string& kind, double u, double v) {
  return hbake::bench::accuracy_map_value(kind, u, v);
}

HeightField make_map(const std::string& kind, int n) {
  return hbake::bench::sample_map(n, [&](double u, double v) { return map_value(kind, u, v); });
}

struct Setting {
  std::string algorithm;
  int directions = 32;
  int steps = 64;
  double radius = 0;  // 0: unlimited
};

hbake::BakeSpec spec_of(const Setting& s, hbake::Borders borders, double depth) {
  nlohmann::json j = {{"quality", "custom"},
                      {"depth", depth},
                      {"borders", borders == hbake::Borders::wrap ? "wrap" : "clamp"},
                      {"outputs", {"shadowed_normal", "ao", "bent_normal"}}};
  j["horizon"] = {{"algorithm", s.algorithm}, {"directions", s.directions}, {"steps", s.steps}};
  if (s.radius > 0) j["horizon"]["max_distance"] = s.radius;
  return hbake::parse_spec(j);
}

struct Errors {
  double sum_c2 = 0, max_c = 0, sum_ao2 = 0, max_ao = 0, sum_b2 = 0, max_b = 0;
  std::size_t n = 0;
  void add(const Errors& o) {
    sum_c2 += o.sum_c2;
    sum_ao2 += o.sum_ao2;
    sum_b2 += o.sum_b2;
    max_c = std::max(max_c, o.max_c);
    max_ao = std::max(max_ao, o.max_ao);
    max_b = std::max(max_b, o.max_b);
    n += o.n;
  }
  nlohmann::json to_json() const {
    return {{"rms_c", std::sqrt(sum_c2 / n)},        {"max_c", max_c},
            {"rms_ao", std::sqrt(sum_ao2 / n)},      {"max_ao", max_ao},
            {"rms_bent_deg", std::sqrt(sum_b2 / n)}, {"max_bent_deg", max_b}};
  }
};

Errors compare(const std::vector<hbake::MapImage>& maps,
               const std::vector<hbake::reference::TexelMaps>& ref) {
  Errors e;
  const auto& c = maps[0].pixels;
  const auto& ao = maps[1].pixels;
  const auto& b = maps[2].pixels;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    double dc2 = 0, dot = 0;
    for (int a = 0; a < 3; ++a) {
      dc2 += std::pow(c[3 * i + a] - ref[i].shadowed_normal[a], 2);
      dot += b[3 * i + a] * ref[i].bent_cosine[a];
    }
    const double deg = std::acos(std::clamp(dot, -1.0, 1.0)) * 180.0 / kPi;
    const double dao = std::abs(ao[i] - ref[i].ao);
    e.sum_c2 += dc2;
    e.max_c = std::max(e.max_c, std::sqrt(dc2));
    e.sum_ao2 += dao * dao;
    e.max_ao = std::max(e.max_ao, dao);
    e.sum_b2 += deg * deg;
    e.max_b = std::max(e.max_b, deg);
    ++e.n;
  }
  return e;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

double time_bake(hbake::Engine& engine, const HeightField& f, const hbake::BakeSpec& spec,
                 int repeat) {
  engine.bake(f, spec);  // warm-up: program builds, caches
  std::vector<double> t;
  for (int i = 0; i < repeat; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    engine.bake(f, spec);
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return median(t);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hbake accuracy and time grid"};
  int error_size = 64, time_size = 256, repeat = 3, reference_directions = 1024;
  double depth = 0.05;
  bool quick = false;
  app.add_option("--error-size", error_size, "maps for errors are N x N");
  app.add_option("--time-size", time_size, "map for timings is N x N");
  app.add_option("--repeat", repeat, "timed bakes per setting (median)");
  app.add_option("--reference-directions", reference_directions, "D of the reference");
  app.add_option("--depth", depth, "height 1.0 = depth x width");
  app.add_flag("--quick", quick, "a small grid (smoke test)");
  CLI11_PARSE(app, argc, argv);

  try {
    hbake::Engine engine;
    const std::vector<std::string> kinds = {"bumps", "noise", "cliffs", "grooves", "spikes"};
    struct Case {
      std::string name;
      HeightField field;
      hbake::Borders borders;
      std::vector<hbake::reference::TexelMaps> ref;
    };
    std::vector<Case> cases;
    for (const auto& k : kinds)
      for (hbake::Borders b : {hbake::Borders::wrap, hbake::Borders::clamp}) {
        Case c{
            k + (b == hbake::Borders::wrap ? "/wrap" : "/clamp"), make_map(k, error_size), b, {}};
        hbake::reference::Options opt;
        opt.borders = b;
        opt.depth = depth;
        opt.directions = reference_directions;
        c.ref = hbake::reference::bake_all(c.field, opt);
        std::cerr << "accuracy: reference " << c.name << "\n";
        cases.push_back(std::move(c));
      }

    std::vector<Setting> grid;
    const std::vector<int> ds =
        quick ? std::vector<int>{8, 32} : std::vector<int>{4, 8, 16, 32, 64, 128, 256};
    const std::vector<int> steps =
        quick ? std::vector<int>{16, 64} : std::vector<int>{8, 16, 32, 64, 128, 256};
    for (int d : ds) grid.push_back({"sweep", d, 64, 0});
    for (int d : ds)
      for (int s : steps) grid.push_back({"march", d, s, 0});
    // Fine marches: where the march reaches the sweep's accuracy (0.125 texel steps at 64^2).
    if (!quick)
      for (int d : {16, 32})
        for (int s : {512, 1024}) grid.push_back({"march", d, s, 0});
    for (double r : {0.1, 0.25})
      for (int d : {16, 32, 64})
        for (int s : {16, 64}) grid.push_back({"march", d, s, r});

    const HeightField timing_map = make_map("noise", time_size);
    for (const Setting& s : grid) {
      Errors all;
      nlohmann::json per_map = nlohmann::json::object();
      for (const Case& c : cases) {
        const auto out = engine.bake(c.field, spec_of(s, c.borders, depth));
        const Errors e = compare(out.maps, c.ref);
        per_map[c.name] = e.to_json();
        all.add(e);
      }
      const hbake::BakeSpec tspec = spec_of(s, hbake::Borders::wrap, depth);
      const double t = time_bake(engine, timing_map, tspec, repeat);
      const hbake::CostEstimate est = hbake::estimate_cost(tspec, hbake::plan_bake(tspec),
                                                           time_size, time_size, engine.lanes());
      nlohmann::json row = {
          {"kind", "grid"},
          {"algorithm", s.algorithm},
          {"directions", s.directions},
          {"steps", s.algorithm == "march" ? nlohmann::json(s.steps) : nlohmann::json(nullptr)},
          {"radius", s.radius > 0 ? nlohmann::json(s.radius) : nlohmann::json(nullptr)},
          {"time_s", t},
          {"time_size", time_size},
          {"model_s", est.seconds},
          {"model_device_mib", est.device_bytes / 1048576.0},
          {"all", all.to_json()},
          {"maps", per_map}};
      std::cout << row.dump() << std::endl;
      std::cerr << "accuracy: " << s.algorithm << " D=" << s.directions << " steps=" << s.steps
                << " r=" << s.radius << " " << t << " s\n";
    }

    // How a texel between two sweep lines takes its horizon (EngineOptions::sweep_sampling):
    // the same maps at D = 32 and 256 (where quadrature error no longer hides the difference).
    for (int mode = 0; mode < 4; ++mode) {
      hbake::EngineOptions eo;
      eo.sweep_sampling = mode;
      hbake::Engine variant("any", eo);
      for (int d : {32, 256}) {
        Errors all;
        nlohmann::json per_map = nlohmann::json::object();
        for (const Case& c : cases) {
          const auto out = variant.bake(c.field, spec_of({"sweep", d, 64, 0}, c.borders, depth));
          const Errors e = compare(out.maps, c.ref);
          per_map[c.name] = e.to_json();
          all.add(e);
        }
        const double t = time_bake(
            variant, timing_map, spec_of({"sweep", d, 64, 0}, hbake::Borders::wrap, depth), repeat);
        nlohmann::json row = {{"kind", "sampling"}, {"mode", mode},         {"directions", d},
                              {"time_s", t},        {"all", all.to_json()}, {"maps", per_map}};
        std::cout << row.dump() << std::endl;
        std::cerr << "accuracy: sampling " << mode << " D=" << d << "\n";
      }
    }

    // The model where it extrapolates: larger maps, both borders.
    const std::vector<Setting> checks = {
        {"sweep", 32, 64, 0}, {"sweep", 16, 64, 0}, {"march", 32, 64, 0}, {"march", 16, 32, 0}};
    for (int n : quick ? std::vector<int>{512} : std::vector<int>{512, 1024, 2048}) {
      const HeightField big = make_map("noise", n);
      for (const Setting& s : checks)
        for (hbake::Borders b : {hbake::Borders::wrap, hbake::Borders::clamp}) {
          if (n == 2048 && b == hbake::Borders::clamp) continue;
          const hbake::BakeSpec spec = spec_of(s, b, depth);
          const double t = time_bake(engine, big, spec, n >= 2048 ? 1 : repeat);
          const hbake::CostEstimate est =
              hbake::estimate_cost(spec, hbake::plan_bake(spec), n, n, engine.lanes());
          nlohmann::json row = {{"kind", "model_check"},
                                {"algorithm", s.algorithm},
                                {"directions", s.directions},
                                {"steps", s.steps},
                                {"size", n},
                                {"borders", b == hbake::Borders::wrap ? "wrap" : "clamp"},
                                {"time_s", t},
                                {"model_s", est.seconds},
                                {"model_device_mib", est.device_bytes / 1048576.0}};
          std::cout << row.dump() << std::endl;
          std::cerr << "accuracy: check " << s.algorithm << " D=" << s.directions << " " << n
                    << "^2 " << t << " s (model " << est.seconds << ")\n";
        }
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hbake_accuracy: error: " << e.what() << "\n";
    return 1;
  }
}
