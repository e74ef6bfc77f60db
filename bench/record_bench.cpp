// What carrying the typed job costs a status read (issue 26): the per-record time to turn a
// stored row's spec and plan into the API's JSON, typed (load_typed_job, then the job view's
// spec_json and explain_plan, as every GET of a changed job and every list entry does) and as
// the JSON-only record did before (parse the stored spec and explained plan, write them back).
// Prints one JSON object; bench/record.sh writes it into docs/service-benchmarks.md.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bake/plan_json.hpp"
#include "bake/planner.hpp"
#include "service/job_view.hpp"
#include "store/job.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

template <class F>
double median_us(int runs, int records, F&& f) {
  std::vector<double> per_record;
  for (int r = 0; r < runs; ++r) {
    const auto t0 = Clock::now();
    std::size_t sink = 0;
    for (int i = 0; i < records; ++i) sink += f();
    const double us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
    per_record.push_back(us / records + (sink == 0 ? 1e-12 : 0.0));
  }
  std::sort(per_record.begin(), per_record.end());
  return per_record[per_record.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hbake record bench: the cost of a typed job record per status read"};
  int runs = 5, records = 20000;
  app.add_option("--runs", runs, "timed runs (the median is reported)");
  app.add_option("--records", records, "records per run");
  CLI11_PARSE(app, argc, argv);

  // A typical job: the default spec with a scene, planned for a 2048^2 map.
  const hbake::BakeSpec spec = hbake::parse_spec(
      {{"outputs", {"normal", "shadowed_normal", "ao", "bent_normal"}},
       {"scene",
        {{"lights",
          {{{"type", "directional"}, {"elevation", {25, 70}}, {"azimuth", {90, 270}}}}}}}});
  const hbake::Plan plan = hbake::plan_bake(spec, hbake::SurfaceFacts{0.8});
  const std::string spec_text = spec.to_json().dump();
  const std::string typed_plan_text = hbake::plan_to_json(plan).dump();
  const std::string explained_text = hbake::explain_plan(spec, plan, 2048, 2048).dump();
  hbake::store::JobRecord base;
  base.id = "j";
  base.input = {{"filename", "h.png"}, {"width", 2048}, {"height", 2048}};

  // The spec and plan part of a read, both ways.
  const double typed = median_us(runs, records, [&] {
    hbake::store::JobRecord job = base;
    hbake::store::load_typed_job(job, json::parse(spec_text), json::parse(typed_plan_text));
    const json view = {{"spec", hbake::store::spec_json(job)},
                       {"plan", hbake::explain_plan(job.spec, job.plan, 2048, 2048)}};
    return view.dump().size();
  });
  const double json_only = median_us(runs, records, [&] {
    const json view = {{"spec", json::parse(spec_text)}, {"plan", json::parse(explained_text)}};
    return view.dump().size();
  });
  // The whole job view of a typed record, for scale.
  const double whole = median_us(runs, records, [&] {
    hbake::store::JobRecord job = base;
    hbake::store::load_typed_job(job, json::parse(spec_text), json::parse(typed_plan_text));
    return hbake::service::to_api_json(std::move(job)).dump().size();
  });
  std::printf("%s\n", json{{"records", records},
                           {"runs", runs},
                           {"typed_us", typed},
                           {"json_only_us", json_only},
                           {"whole_view_us", whole},
                           {"ratio", typed / json_only}}
                          .dump()
                          .c_str());
  return 0;
}
