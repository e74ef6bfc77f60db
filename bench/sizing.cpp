// Sizing a bake machine from the cost model (bake/cost_model.hpp): for each map size and a few
// specs, the time on the reference machine and the memory a bake holds: device buffers at their
// peak and in the largest single buffer (a GPU's CL_DEVICE_MAX_MEM_ALLOC_SIZE bounds that one),
// the host's own, and a whole process on a CPU device (whose buffers are host memory). Nothing
// is baked; bench/sizing.sh writes the table into docs/sizing.md.
#include <CLI/CLI.hpp>

#include <cstdint>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bake/cost_model.hpp"
#include "bake/planner.hpp"
#include "bake/spec.hpp"

namespace {

struct Row {
  const char* label;
  nlohmann::json spec;
};

double mib(std::uint64_t bytes) {
  return static_cast<double>(bytes) / (1024.0 * 1024.0);
}

std::string seconds_text(double s) {
  char buf[32];
  if (s < 10)
    std::snprintf(buf, sizeof buf, "%.2f", s);
  else if (s < 100)
    std::snprintf(buf, sizeof buf, "%.1f", s);
  else
    std::snprintf(buf, sizeof buf, "%.0f", s);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"the cost model's time and memory per map size (docs/sizing.md)"};
  std::vector<int> sizes{1024, 2048, 4096, 8192, 16384};
  int lanes = 16;
  app.add_option("--sizes", sizes, "square map sizes")->capture_default_str();
  app.add_option("--lanes", lanes, "texels per work-item (16: the reference CPU; GPUs run 1)")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  const std::vector<Row> rows = {
      {"default (production; shadowed_normal, ao, normal)", nlohmann::json::object()},
      {"draft; shadowed_normal, ao, normal", {{"quality", "draft"}}},
      {"production; every map of the horizons",
       {{"outputs", {"normal", "shadowed_normal", "ao", "bent_normal", "horizon"}}}},
      {"normal only", {{"outputs", {"normal"}}}},
  };
  std::cout << "| size | spec | seconds (reference) | device MiB | largest buffer MiB | host MiB "
               "| process on a CPU device MiB |\n|---|---|---|---|---|---|---|\n";
  for (const int n : sizes) {
    for (const Row& r : rows) {
      const hbake::BakeSpec spec = hbake::parse_spec(r.spec);
      const hbake::CostEstimate e = hbake::estimate_cost(spec, hbake::plan_bake(spec), n, n, lanes);
      std::printf("| %d² | %s | %s | %.0f | %.0f | %.0f | %.0f |\n", n, r.label,
                  seconds_text(e.seconds).c_str(), mib(e.device_bytes), mib(e.largest_buffer_bytes),
                  mib(e.host_bytes), mib(e.process_peak_bytes()));
    }
  }
  return 0;
}
