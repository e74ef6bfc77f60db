// hbaked: the bake daemon's executable. `bake` runs one bake without the service; `devices`
// lists OpenCL devices. Thin: parse flags, make one call, map the result to an exit code.
#include <unistd.h>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <fstream>
#include <iostream>

#include "bake/engine.hpp"
#include "bake/oneshot.hpp"
#include "bake/spec.hpp"
#include "cl/devices.hpp"
#include "common/error.hpp"
#include "service/service.hpp"

namespace {

struct BakeFlags {
  std::string height, out, spec_file, outputs, borders, quality, algorithm, normal_y, format, bent,
      channel, device, file;
  double depth = 0.0, max_distance = 0.0;
  int directions = 0, steps = 0, lanes = 0, map_azimuths = 0;
  bool quiet = false;
  bool preview = false, rnm_unshadowed = false;
};

// The spec file first, then each flag given on the command line overrides its field; one
// parse_spec call validates the result, so flags and files share every check and message.
nlohmann::json spec_json(const BakeFlags& f, const CLI::App& cmd) {
  nlohmann::json j = nlohmann::json::object();
  if (!f.spec_file.empty()) {
    std::ifstream in(f.spec_file);
    if (!in)
      throw hbake::Error(hbake::ErrorCode::io, "cannot open spec file '" + f.spec_file + "'");
    try {
      j = nlohmann::json::parse(in);
    } catch (const nlohmann::json::parse_error& e) {
      throw hbake::Error(hbake::ErrorCode::invalid_spec,
                         "spec file '" + f.spec_file + "' is not valid JSON: " + e.what(), "spec");
    }
  }
  auto given = [&](const char* name) { return cmd.count(name) > 0; };
  if (given("--outputs")) {
    nlohmann::json list = nlohmann::json::array();
    std::size_t start = 0;
    while (start <= f.outputs.size()) {
      const std::size_t comma = f.outputs.find(',', start);
      list.push_back(f.outputs.substr(start, comma - start));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    j["outputs"] = list;
  }
  if (given("--depth")) j["depth"] = f.depth;
  if (given("--borders")) j["borders"] = f.borders;
  if (given("--quality")) j["quality"] = f.quality;
  if (given("--algorithm")) j["horizon"]["algorithm"] = f.algorithm;
  if (given("--directions")) j["horizon"]["directions"] = f.directions;
  if (given("--steps")) j["horizon"]["steps"] = f.steps;
  if (given("--max-distance")) j["horizon"]["max_distance"] = f.max_distance;
  if (given("--horizon-azimuths")) j["horizon"]["map_azimuths"] = f.map_azimuths;
  if (given("--normal-y")) j["format"]["normal_y"] = f.normal_y;
  if (given("--format")) j["format"]["type"] = f.format;
  if (given("--file")) j["format"]["file"] = f.file;
  if (given("--bent-weighting")) j["bent_normal"]["weighting"] = f.bent;
  if (f.rnm_unshadowed) j["rnm"]["shadowed"] = false;
  if (f.preview) j["preview"] = true;
  if (given("--channel")) j["channel"] = f.channel;
  if (given("--device")) j["device"] = f.device;
  return j;
}

int run_bake(const BakeFlags& f, const CLI::App& cmd) {
  hbake::PipelineRequest req;
  req.height_path = f.height;
  req.out_dir = f.out;
  req.input = {{"file", f.height}};
  req.spec = hbake::parse_spec(spec_json(f, cmd));
  hbake::Engine engine(req.spec.device, hbake::EngineOptions{f.lanes, 0});
  const bool tty = !f.quiet && ::isatty(STDERR_FILENO);
  hbake::ProgressCallback progress;
  if (tty)
    progress = [](const hbake::BakeProgress& p) {
      if (p.eta_seconds >= 0.0)
        std::fprintf(stderr, "\r%-20s %5.1f%%  ETA %6.1f s", p.stage.c_str(), 100.0 * p.fraction,
                     p.eta_seconds);
      else
        std::fprintf(stderr, "\r%-20s %5.1f%%", p.stage.c_str(), 100.0 * p.fraction);
      std::fflush(stderr);
    };
  const nlohmann::json manifest = hbake::run_pipeline(engine, req, progress).manifest;
  if (tty) std::fprintf(stderr, "\n");
  if (!f.quiet) {
    std::cout << "baked " << manifest["input"]["width"] << "x" << manifest["input"]["height"]
              << " on " << manifest["device"]["id"].get<std::string>() << " in "
              << manifest["seconds"].get<double>() << " s:";
    for (const auto& o : manifest["outputs"]) std::cout << " " << o["file"].get<std::string>();
    std::cout << " -> " << f.out << "\n";
  }
  return 0;
}

int run_devices(bool json) {
  const auto devices = hbake::cl::list_devices();
  if (json) {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& d : devices)
      list.push_back({{"id", d.id},
                      {"name", d.name},
                      {"kind", d.kind},
                      {"platform", d.platform},
                      {"version", d.version},
                      {"driver_version", d.driver_version},
                      {"compute_units", d.compute_units},
                      {"global_memory_bytes", d.global_memory_bytes}});
    std::cout << list.dump(2) << "\n";
    return 0;
  }
  if (devices.empty()) std::cout << "no OpenCL devices found\n";
  for (const auto& d : devices)
    std::cout << d.id << "\t" << d.kind << "\t" << d.name << " (" << d.platform << ", "
              << d.compute_units << " compute units, " << (d.global_memory_bytes >> 20)
              << " MiB)\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hbaked: OpenCL height-map bake daemon"};
  app.require_subcommand(1);

  BakeFlags f;
  CLI::App* bake = app.add_subcommand("bake", "bake one height map into DIR without the service");
  bake->add_option("height", f.height, "height map (PNG, TIFF, EXR, ...)")->required();
  bake->add_option("--out,-o", f.out, "output folder (DIR/<map>.exr, DIR/manifest.json)")
      ->required();
  bake->add_option("--spec", f.spec_file, "bake spec JSON file; flags override its fields");
  bake->add_option("--outputs", f.outputs,
                   "comma-separated maps: normal,shadowed_normal,ao,bent_normal,rnm,horizon");
  bake->add_option("--depth", f.depth, "height 1.0 = depth x texture width (default 0.05)");
  bake->add_option("--borders", f.borders, "wrap (tileable, default) | clamp");
  bake->add_option("--quality", f.quality, "draft | production (default) | reference | custom");
  bake->add_option("--algorithm", f.algorithm,
                   "sweep (exact, unlimited range) | march | exact (CPU reference)");
  bake->add_option("--directions", f.directions, "azimuths for the integration");
  bake->add_option("--steps", f.steps, "march samples per direction");
  bake->add_option("--max-distance", f.max_distance,
                   "horizon search radius as a fraction of the width (default unlimited)");
  bake->add_option("--horizon-azimuths", f.map_azimuths, "channels of the horizon map");
  bake->add_option("--normal-y", f.normal_y, "+Y (OpenGL, default) | -Y (DirectX, Unreal)");
  bake->add_option("--format", f.format, "half (default) | float");
  bake->add_option("--file", f.file, "exr (default) | png16 | tiff16");
  bake->add_option("--bent-weighting", f.bent, "cosine (default) | uniform");
  bake->add_option("--channel", f.channel, "height channel: auto | 0-3 | R | G | B | A | Y");
  bake->add_option("--device", f.device, "any (default) | cpu | gpu | a device id");
  bake->add_option("--lanes", f.lanes,
                   "texels per work-item: 1,2,4,8,16 (default: CPU vector width; GPUs 1)");
  bake->add_flag("--rnm-unshadowed", f.rnm_unshadowed,
                 "rnm: the classic weights max(0, N.b_i) (default: self-shadowed)");
  bake->add_flag("--preview", f.preview,
                 "also write DIR/preview.png (maps side by side and a lit render)");
  bake->add_flag("--quiet,-q", f.quiet, "print nothing on success");

  hbake::service::ServeOptions serve_opts;
  CLI::App* serve = app.add_subcommand("serve", "run the bake daemon (HTTP API, durable queue)");
  serve->add_option("--listen", serve_opts.listen, "host:port (port 0: any free port)")
      ->capture_default_str();
  serve->add_option("--data-dir", serve_opts.data_dir, "jobs database, inputs and outputs")
      ->capture_default_str();
  serve->add_option("--devices", serve_opts.devices, "all, or a comma list of device ids/kinds")
      ->capture_default_str();
  serve->add_option("--max-queue", serve_opts.max_queue, "queued jobs before 429")
      ->capture_default_str();
  serve->add_option("--max-upload-mb", serve_opts.max_upload_mb, "request body limit")
      ->capture_default_str();
  serve->add_option("--max-pixels", serve_opts.max_pixels, "height-map pixel limit")
      ->capture_default_str();
  serve->add_option("--threads", serve_opts.threads, "request threads besides event streams")
      ->capture_default_str();
  serve->add_option("--max-streams", serve_opts.max_streams, "concurrent event streams")
      ->capture_default_str();
  serve
      ->add_option("--drain-seconds", serve_opts.drain_seconds,
                   "on SIGTERM, how long running jobs may finish before they are re-queued")
      ->capture_default_str();

  bool devices_json = false;
  CLI::App* devices = app.add_subcommand("devices", "list OpenCL devices");
  devices->add_flag("--json", devices_json, "machine-readable output");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    if (bake->parsed()) return run_bake(f, *bake);
    if (serve->parsed()) {
      hbake::service::Service service(serve_opts);
      service.start(true);
      service.run();
      return 0;
    }
    return run_devices(devices_json);
  } catch (const hbake::Error& e) {
    std::cerr << "hbaked: error: " << e.what() << "\n";
    return e.code() == hbake::ErrorCode::invalid_spec ? 2 : 1;
  } catch (const std::exception& e) {
    std::cerr << "hbaked: error: " << e.what() << "\n";
    return 1;
  }
}
