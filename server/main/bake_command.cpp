// hbaked bake HEIGHT --out DIR and hbaked plan HEIGHT: one bake through the pipeline the service
// runs (bake/pipeline.hpp), or its plan, with the spec flags of the field table (less those only
// the service's queue reads: --priority).
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

#include "bake/engine.hpp"
#include "bake/pipeline.hpp"
#include "bake/planner.hpp"
#include "bake/spec.hpp"
#include "common/error.hpp"
#include "io/height_reader.hpp"
#include "main/command.hpp"
#include "spec/spec_flags.hpp"

namespace hbake::daemon {
namespace {

struct BakeFlags {
  std::string height, out;
  cli::SpecFlags spec;  // --spec FILE and the flags laid over it
  int lanes = 0;
  bool quiet = false;
};

BakeSpec spec_of(const cli::SpecFlags& flags) {
  try {
    // One parse_spec call validates the result, so flags and files share every check and message.
    return parse_spec(cli::spec_from_flags(flags));
  } catch (const cli::SpecFileError& e) {
    throw Error(ErrorCode::invalid_spec, e.what(), "spec");
  }
}

// The stage and its percentage on one line of stderr, rewritten in place.
ProgressCallback terminal_progress() {
  return [](const BakeProgress& p) {
    if (p.eta_seconds >= 0.0)
      std::fprintf(stderr, "\r%-20s %5.1f%%  ETA %6.1f s", p.stage.c_str(), 100.0 * p.fraction,
                   p.eta_seconds);
    else
      std::fprintf(stderr, "\r%-20s %5.1f%%", p.stage.c_str(), 100.0 * p.fraction);
    std::fflush(stderr);
  };
}

PipelineRequest request_of(const BakeFlags& f) {
  PipelineRequest req;
  req.height_path = f.height;
  req.out_dir = f.out;
  req.input = {{"file", f.height}};
  if (f.spec.albedo_file) {
    req.albedo_path = *f.spec.albedo_file;
    req.input["albedo"] = {{"file", *f.spec.albedo_file}};
  }
  req.spec = spec_of(f.spec);
  req.plan = plan_bake(req.spec);
  return req;
}

int run_bake(const BakeFlags& f) {
  const PipelineRequest req = request_of(f);
  Engine engine(req.spec.device, EngineOptions{f.lanes, 0});
  const bool tty = !f.quiet && ::isatty(STDERR_FILENO);
  const nlohmann::json manifest =
      run_pipeline(engine, req, tty ? terminal_progress() : ProgressCallback{}).manifest;
  if (tty) std::fprintf(stderr, "\n");
  for (const auto& w : manifest["warnings"])
    std::fprintf(stderr, "hbaked: warning: %s\n", w.get<std::string>().c_str());
  if (!f.quiet) {
    std::cout << "baked " << manifest["input"]["width"] << "x" << manifest["input"]["height"]
              << " on " << manifest["device"]["id"].get<std::string>() << " in "
              << manifest["seconds"].get<double>() << " s:";
    for (const auto& o : manifest["outputs"]) std::cout << " " << o["file"].get<std::string>();
    std::cout << " -> " << f.out << "\n";
  }
  return 0;
}

// What a bake would run and why, with its cost, as JSON; nothing is baked and no device is
// opened.
int run_plan(const BakeFlags& f) {
  const BakeSpec spec = spec_of(f.spec);
  io::ReadOptions read;
  read.channel = spec.channel;
  const HeightField field = io::read_height_file(f.height, read);
  std::optional<HeightField> albedo;
  if (f.spec.albedo_file) albedo = io::read_height_file(*f.spec.albedo_file);
  std::cout << plan_for(field, spec, albedo ? &*albedo : nullptr).dump(2) << "\n";
  return 0;
}

}  // namespace

Command add_bake_command(CLI::App& app) {
  auto f = std::make_shared<BakeFlags>();
  CLI::App* bake = app.add_subcommand("bake", "bake one height map into DIR without the service");
  bake->add_option("height", f->height, "height map (PNG, TIFF, EXR, ...)")->required();
  bake->add_option("--out,-o", f->out, "output folder (DIR/<map>.exr, DIR/manifest.json)")
      ->required();
  cli::add_spec_flags(*bake, f->spec, cli::SpecFlagSet::one_shot);
  bake->add_option("--lanes", f->lanes,
                   "texels per work-item: 1,2,4,8,16 (default: CPU vector width; GPUs 1)");
  bake->add_flag("--quiet,-q", f->quiet, "print nothing on success");
  return {bake, [f] { return run_bake(*f); }};
}

Command add_plan_command(CLI::App& app) {
  auto f = std::make_shared<BakeFlags>();
  CLI::App* plan = app.add_subcommand(
      "plan", "what a bake of HEIGHT would run and why, with its cost (JSON; nothing is baked)");
  plan->add_option("height", f->height, "height map (PNG, TIFF, EXR, ...)")->required();
  cli::add_spec_flags(*plan, f->spec, cli::SpecFlagSet::one_shot);
  return {plan, [f] { return run_plan(*f); }};
}

}  // namespace hbake::daemon
