// Engine benchmark: one configuration per process (so peak RSS is that configuration's),
// `--warmup` untimed bakes (program builds, caches; default 1), then `repeat` timed bakes; prints
// one JSON object with the median of each stage, the median total, throughput and peak memory.
#include <omp.h>
#include <sys/resource.h>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>

#include "bake/engine.hpp"
#include "bake/spec.hpp"
#include "native_sweep.hpp"
#include "procedural.hpp"

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hbake engine benchmark"};
  int size = 1024, lanes = 0, repeat = 3;
  std::string quality = "production", outputs = "all", device = "any";
  app.add_option("--size", size, "map is size x size texels");
  app.add_option("--quality", quality, "draft | production | reference");
  app.add_option("--outputs", outputs, "all | normal");
  app.add_option("--lanes", lanes, "texels per work-item (0: device default)");
  app.add_option("--repeat", repeat, "timed bakes after the warm-up")
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.add_option("--device", device, "any | cpu | gpu | id");
  std::string algorithm, borders = "wrap";
  int directions = 0, steps = 0, sweep_batch = 0;
  app.add_option("--algorithm", algorithm, "march | sweep | exact (default: the preset's)");
  app.add_option("--directions", directions, "azimuths (default: the preset's)");
  app.add_option("--steps", steps, "march steps (default: the preset's)");
  app.add_option("--borders", borders, "wrap | clamp");
  app.add_option(
      "--sweep-batch", sweep_batch,
      "sweep: directions per integration launch (rounded up to whole groups of HB_DIR_GROUP = 4)");
  int warmup = 1;
  app.add_option("--warmup", warmup,
                 "untimed bakes first (0 for the largest maps once the program cache is warm)");
  bool baseline = false;
  app.add_flag("--baseline", baseline,
               "also time the native scalar C++/OpenMP sweep (bench/native_sweep.hpp) on the same "
               "map in this process, and compare its maps with the engine's (wrap, sweep, all)");
  CLI11_PARSE(app, argc, argv);

  try {
    nlohmann::json spec_json = {{"quality", quality}, {"depth", 0.05}, {"borders", borders}};
    if (!algorithm.empty()) spec_json["horizon"]["algorithm"] = algorithm;
    if (directions > 0) spec_json["horizon"]["directions"] = directions;
    if (steps > 0) spec_json["horizon"]["steps"] = steps;
    spec_json["outputs"] =
        outputs == "normal"
            ? nlohmann::json::array({"normal"})
            : nlohmann::json::array({"normal", "shadowed_normal", "ao", "bent_normal", "horizon"});
    const hbake::BakeSpec spec = hbake::parse_spec(spec_json);
    const hbake::HeightField field = hbake::bench::terrain(size);
    hbake::EngineOptions options;
    options.lanes = lanes;
    options.sweep_batch = sweep_batch;
    hbake::Engine engine(device, options);
    for (int i = 0; i < warmup; ++i) engine.bake(field, spec);  // program builds, binary cache

    std::map<std::string, std::vector<double>> stages;
    std::vector<double> totals;
    std::vector<hbake::MapImage> last_maps;
    for (int i = 0; i < repeat; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      auto out = engine.bake(field, spec);
      totals.push_back(
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      for (const auto& s : out.stages) stages[s.stage].push_back(s.seconds);
      // Only the last bake's maps are kept (for --baseline): a previous bake's maps alive
      // during the next one would add an output set to the peak measured below.
      if (i + 1 == repeat) last_maps = std::move(out.maps);
    }
    nlohmann::json stage_json = nlohmann::json::object();
    for (auto& [name, v] : stages) stage_json[name] = median(v);
    const hbake::CostEstimate model = engine.estimate(spec, hbake::plan_bake(spec), size, size);
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    const double texel_dirs = static_cast<double>(size) * size * spec.horizon.directions;
    const double integrate = stage_json.value("horizon_integrate", 0.0);
    nlohmann::json result = {
        {"size", size},
        {"warmup", warmup},
        {"quality", quality},
        {"outputs", outputs},
        {"directions", spec.horizon.directions},
        {"steps", spec.horizon.steps},
        {"algorithm", hbake::algorithm_name(spec.horizon.algorithm)},
        {"borders", borders},
        {"device", engine.device_info().id + " " + engine.device_info().name},
        {"lanes", engine.lanes()},
        {"repeat", repeat},
        {"median_total_s", median(totals)},
        {"min_total_s", *std::min_element(totals.begin(), totals.end())},
        {"max_total_s", *std::max_element(totals.begin(), totals.end())},
        {"median_stage_s", stage_json},
        {"integrate_mtexel_dirs_per_s", integrate > 0 ? texel_dirs / integrate / 1e6 : 0.0},
        {"peak_rss_mib", static_cast<double>(usage.ru_maxrss) / 1024.0},
        // What the cost model says the bake holds (engine.estimate), to set against the peak.
        {"model_device_mib", static_cast<double>(model.device_bytes) / 1048576.0},
        {"model_host_mib", static_cast<double>(model.host_bytes) / 1048576.0},
        {"model_peak_mib", static_cast<double>(model.process_peak_bytes()) / 1048576.0}};
    if (baseline) {
      if (outputs != "all" || borders != "wrap" ||
          spec.horizon.algorithm != hbake::Algorithm::sweep)
        throw std::runtime_error("--baseline compares the wrap sweep with every map");
      // Interleaved with nothing else: one warm-up (page faults, OpenMP's threads), then
      // `repeat` timed bakes, right after the engine's in the same process.
      hbake::native::bake(field, spec.depth, spec.horizon.directions);
      std::vector<double> native_integrate, native_total, native_sweep;
      hbake::native::Maps native;
      for (int i = 0; i < repeat; ++i) {
        native = hbake::native::bake(field, spec.depth, spec.horizon.directions);
        native_integrate.push_back(native.horizon_integrate_s);
        native_total.push_back(native.total_s);
        native_sweep.push_back(native.sweep_s);
      }
      const auto agree = hbake::native::compare(native, last_maps);
      const double n_integrate = median(native_integrate);
      auto diff = [](const hbake::native::Difference& d) {
        return nlohmann::json{{"max_abs", d.max_abs}, {"rms", d.rms}, {"over_1e3", d.over_1e3}};
      };
      result["native"] = {
          {"threads", omp_get_max_threads()},
          {"median_horizon_integrate_s", n_integrate},
          {"median_total_s", median(native_total)},
          {"median_sweep_s", median(native_sweep)},
          {"integrate_mtexel_dirs_per_s", n_integrate > 0 ? texel_dirs / n_integrate / 1e6 : 0.0},
          {"engine_speedup", integrate > 0 ? n_integrate / integrate : 0.0},
          {"difference",
           {{"shadowed_normal", diff(agree.shadowed_normal)},
            {"ao", diff(agree.ao)},
            {"bent_normal", diff(agree.bent_normal)}}}};
    }
    std::cout << result.dump() << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hbake_bench: error: " << e.what() << "\n";
    return 1;
  }
}
