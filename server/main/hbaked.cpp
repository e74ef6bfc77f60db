// hbaked: the bake daemon's executable. `bake` runs one bake without the service; `devices`
// lists OpenCL devices; `store recover` rebuilds a lost job database from the job folders. Thin:
// parse flags, make one call, map the result to an exit code.
#include <unistd.h>
#include <optional>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <fstream>
#include <iostream>

#include "bake/engine.hpp"
#include "bake/map_file.hpp"
#include "bake/pipeline.hpp"
#include "bake/planner.hpp"
#include "bake/spec.hpp"
#include "cl/devices.hpp"
#include "common/error.hpp"
#include "io/height_reader.hpp"
#include "io/map_writer.hpp"
#include "service/auth.hpp"
#include "service/data_dir.hpp"
#include "service/service.hpp"
#include "spec/spec_flags.hpp"

namespace {

struct BakeFlags {
  std::string height, out;
  hbake::cli::SpecFlags spec;  // --spec FILE and the flags laid over it
  int lanes = 0;
  bool quiet = false;
};

hbake::BakeSpec spec_of(const hbake::cli::SpecFlags& flags) {
  try {
    // One parse_spec call validates the result, so flags and files share every check and message.
    return hbake::parse_spec(hbake::cli::spec_from_flags(flags));
  } catch (const hbake::cli::SpecFileError& e) {
    throw hbake::Error(hbake::ErrorCode::invalid_spec, e.what(), "spec");
  }
}

int run_bake(const BakeFlags& f) {
  hbake::PipelineRequest req;
  req.height_path = f.height;
  req.out_dir = f.out;
  req.input = {{"file", f.height}};
  if (f.spec.albedo_file) {
    req.albedo_path = *f.spec.albedo_file;
    req.input["albedo"] = {{"file", *f.spec.albedo_file}};
  }
  req.spec = spec_of(f.spec);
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

// `hbaked plan HEIGHT [flags]`: what a bake would run and why, with its cost, as JSON; nothing
// is baked and no device is opened.
int run_plan(const BakeFlags& f) {
  const hbake::BakeSpec spec = spec_of(f.spec);
  hbake::io::ReadOptions read;
  read.channel = spec.channel;
  const hbake::HeightField field = hbake::io::read_height_file(f.height, read);
  std::optional<hbake::HeightField> albedo;
  if (f.spec.albedo_file) albedo = hbake::io::read_height_file(*f.spec.albedo_file);
  std::cout << hbake::plan_for(field, spec, albedo ? &*albedo : nullptr).dump(2) << "\n";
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

struct TokenFlags {
  std::string data_dir = "./var";
  std::string store = "sqlite";
  std::string name, tenant, scope = "submit", which;
  bool json = false;
};

int run_token(const CLI::App& create, const CLI::App& list, const TokenFlags& t) {
  hbake::service::TokenStore store(t.data_dir, t.store);
  if (create.parsed()) {
    const auto scope = hbake::service::parse_scope(t.scope);
    if (!scope)
      throw hbake::Error(hbake::ErrorCode::invalid_spec,
                         "--scope is read, submit or admin, not '" + t.scope + "'", "scope");
    const std::string tenant = t.tenant.empty() ? t.name : t.tenant;
    const std::string token = store.create(t.name, tenant, *scope);
    std::cerr << "hbaked: token '" << t.name << "' (tenant " << tenant << ", scope " << t.scope
              << "); shown once, only its hash is stored:\n";
    std::cout << token << "\n";
    return 0;
  }
  if (list.parsed()) {
    const auto tokens = store.list();
    if (t.json) {
      nlohmann::json out = nlohmann::json::array();
      for (const auto& k : tokens)
        out.push_back({{"id", k.id},
                       {"name", k.name},
                       {"tenant", k.tenant},
                       {"scope", hbake::service::scope_name(k.scope)},
                       {"created_at", k.created_at},
                       {"revoked_at", k.revoked_at.empty() ? nlohmann::json(nullptr)
                                                           : nlohmann::json(k.revoked_at)}});
      std::cout << out.dump(2) << "\n";
      return 0;
    }
    for (const auto& k : tokens)
      std::cout << k.id << "\t" << k.name << "\t" << k.tenant << "\t"
                << hbake::service::scope_name(k.scope) << "\t" << k.created_at << "\t"
                << (k.revoked_at.empty() ? "valid" : "revoked " + k.revoked_at) << "\n";
    return 0;
  }
  if (!store.revoke(t.which)) {
    std::cerr << "hbaked: no valid token named or with id '" << t.which << "'\n";
    return 1;
  }
  std::cerr << "hbaked: revoked '" << t.which << "'\n";
  return 0;
}

int run_recover(const std::string& data_dir) {
  const auto report = hbake::service::recover_store(data_dir);
  if (!report.moved_aside.empty())
    std::cout << "moved the old database aside to " << report.moved_aside << "\n";
  for (const auto& s : report.skipped) std::cout << "skipped " << s << "\n";
  std::cout << "recovered " << report.succeeded + report.queued << " job(s) into " << data_dir
            << "/jobs.sqlite: " << report.succeeded << " succeeded, " << report.queued
            << " queued, " << report.skipped.size() << " skipped\n";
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
  hbake::cli::add_spec_flags(*bake, f.spec);
  bake->add_option("--lanes", f.lanes,
                   "texels per work-item: 1,2,4,8,16 (default: CPU vector width; GPUs 1)");
  bake->add_flag("--quiet,-q", f.quiet, "print nothing on success");

  BakeFlags plan_flags;
  CLI::App* plan = app.add_subcommand(
      "plan", "what a bake of HEIGHT would run and why, with its cost (JSON; nothing is baked)");
  plan->add_option("height", plan_flags.height, "height map (PNG, TIFF, EXR, ...)")->required();
  hbake::cli::add_spec_flags(*plan, plan_flags.spec);

  hbake::service::ServeOptions serve_opts;
  CLI::App* serve = app.add_subcommand("serve", "run the bake daemon (HTTP API, durable queue)");
  serve->add_option("--listen", serve_opts.listen, "host:port (port 0: any free port)")
      ->capture_default_str();
  serve->add_option("--data-dir", serve_opts.data_dir, "jobs database, inputs and outputs")
      ->capture_default_str();
  serve
      ->add_option("--store", serve_opts.store,
                   "job store: sqlite (DATA/jobs.sqlite) or postgresql://USER@HOST:PORT/DB, "
                   "a database the daemons of a farm share")
      ->capture_default_str();
  serve
      ->add_option("--heartbeat-seconds", serve_opts.heartbeat_seconds,
                   "how often this daemon tells the store it is alive")
      ->capture_default_str();
  serve
      ->add_option("--lease-seconds", serve_opts.lease_seconds,
                   "a daemon silent this long loses its running jobs to the others")
      ->capture_default_str();
  serve
      ->add_option("--max-attempts", serve_opts.max_attempts,
                   "claims a job gets before it fails (worker_lost)")
      ->capture_default_str();
  serve
      ->add_option("--role", serve_opts.role,
                   "all: API and devices; api: the API only (jobs run on the farm's workers); "
                   "worker: devices only, HTTP health and metrics (a farm: --store postgresql://)")
      ->capture_default_str();
  serve->add_option("--port-file", serve_opts.port_file,
                    "where the bound port is written (default DATA/hbaked.port; give each daemon "
                    "of a shared data dir its own)");
  std::string devices_list = "all";
  serve
      ->add_option("--devices", devices_list,
                   "all, a comma list of device ids/kinds, or none (queue only)")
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
  serve
      ->add_option("--header-timeout", serve_opts.header_timeout_seconds,
                   "seconds a request's headers may take to arrive")
      ->check(CLI::Range(1, 3600))
      ->capture_default_str();
  serve
      ->add_option("--idle-timeout", serve_opts.idle_timeout_seconds,
                   "seconds an idle keep-alive connection stays open")
      ->check(CLI::Range(1, 3600))
      ->capture_default_str();
  serve
      ->add_option("--min-body-rate", serve_opts.min_body_kib_per_second,
                   "KiB/s below which an upload is cut off (after a 5 s grace; 0: no minimum)")
      ->check(CLI::Range(0, 1 << 20))
      ->capture_default_str();
  serve
      ->add_option("--auth", serve_opts.auth,
                   "none (loopback listen only) or token (every /v1 route needs a bearer token)")
      ->check(CLI::IsMember({"none", "token"}))
      ->capture_default_str();
  serve
      ->add_option("--tenant-max-queued", serve_opts.tenant_max_queued,
                   "queued jobs per tenant before 429 (0: no limit)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  serve
      ->add_option("--tenant-rate", serve_opts.tenant_submissions_per_minute,
                   "submissions per minute per tenant before 429 (0: no limit)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  serve
      ->add_option("--max-uploads-in-flight-mb", serve_opts.max_uploads_in_flight_mb,
                   "request bodies being received at once before 503")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  serve->add_option("--tls-cert", serve_opts.tls_cert, "PEM certificate chain: serve HTTPS")
      ->check(CLI::ExistingFile);
  serve->add_option("--tls-key", serve_opts.tls_key, "PEM private key of --tls-cert")
      ->check(CLI::ExistingFile);

  TokenFlags token_flags;
  CLI::App* token = app.add_subcommand("token", "bearer tokens for --auth token");
  token->require_subcommand(1);
  token->add_option("--data-dir", token_flags.data_dir, "the daemon's data dir")
      ->capture_default_str();
  CLI::App* token_create = token->add_subcommand("create", "make a token; prints it once");
  token_create->add_option("--name", token_flags.name, "a unique name, e.g. the tool or user")
      ->required();
  token_create->add_option("--scope", token_flags.scope, "read, submit or admin")
      ->check(CLI::IsMember({"read", "submit", "admin"}))
      ->capture_default_str();
  token_create->add_option("--tenant", token_flags.tenant,
                           "whose jobs it sees and submits (default: its name)");
  CLI::App* token_list = token->add_subcommand("list", "every token: id, name, tenant, scope");
  token_list->add_flag("--json", token_flags.json, "machine-readable output");
  CLI::App* token_revoke = token->add_subcommand("revoke", "revoke a token by name or id");
  token_revoke->add_option("TOKEN", token_flags.which, "its name or id (token list)")->required();
  for (CLI::App* sub : {token_create, token_list, token_revoke}) {
    sub->add_option("--data-dir", token_flags.data_dir, "the daemon's data dir")
        ->capture_default_str();
    sub->add_option("--store", token_flags.store,
                    "the daemons' --store: sqlite (DATA/tokens.sqlite) or postgresql://... (the "
                    "farm's database)")
        ->capture_default_str();
  }

  serve
      ->add_option("--retain-hours", serve_opts.retain_hours,
                   "purge finished jobs (record and files) this many hours after they finished; "
                   "0: keep them forever")
      ->check(CLI::Range(0.0, 1e6))
      ->capture_default_str();

  std::string store_dir = "./var";
  CLI::App* store =
      app.add_subcommand("store", "maintain a data dir's job store (no daemon on it)");
  store->require_subcommand(1);
  CLI::App* recover = store->add_subcommand(
      "recover",
      "rebuild DIR/jobs.sqlite from the job folders: jobs with a valid manifest come back "
      "succeeded, the rest queued; a damaged or empty database is moved aside");
  recover->add_option("--data-dir", store_dir, "the daemon's data dir")->capture_default_str();

  struct {
    std::string dir, out, method = "shadowed_normal";
    std::vector<double> light;
  } render_flags;
  CLI::App* render_cmd = app.add_subcommand(
      "render", "the lit render of baked maps under one light (METHOD 5), as a float EXR");
  render_cmd
      ->add_option("maps", render_flags.dir, "folder of a bake's maps (DIR/<map>.exr, .png, .tif)")
      ->required()
      ->check(CLI::ExistingDirectory);
  render_cmd
      ->add_option("--light", render_flags.light, "elevation,azimuth in degrees (tangent frame)")
      ->required()
      ->delimiter(',')
      ->expected(2);
  render_cmd
      ->add_option("--method", render_flags.method,
                   "shadowed_normal (max(0, L.c)) | normal | bent_normal (with ao) | rnm")
      ->check(CLI::IsMember({"shadowed_normal", "normal", "bent_normal", "rnm"}))
      ->capture_default_str();
  render_cmd->add_option("--out,-o", render_flags.out, "the EXR to write (one channel Y, float)")
      ->required();

  bool devices_json = false;
  CLI::App* devices = app.add_subcommand("devices", "list OpenCL devices");
  devices->add_flag("--json", devices_json, "machine-readable output");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    if (bake->parsed()) return run_bake(f);
    if (plan->parsed()) return run_plan(plan_flags);
    if (serve->parsed()) {
      serve_opts.devices = hbake::cli::split_list(devices_list);
      hbake::service::Service service(serve_opts);
      service.start(true);
      service.run();
      return 0;
    }
    if (token->parsed()) return run_token(*token_create, *token_list, token_flags);
    if (recover->parsed()) return run_recover(store_dir);
    if (render_cmd->parsed()) {
      using hbake::render::Method;
      const std::string& m = render_flags.method;
      const Method method = hbake::render::method_from_name(m).value();
      const hbake::MapImage lit = hbake::render_map_files(
          render_flags.dir, method, render_flags.light.at(0), render_flags.light.at(1));
      const auto bytes = hbake::io::encode_map(
          lit, {hbake::io::FileFormat::exr, hbake::io::PixelType::float32, "zip"});
      std::ofstream out(render_flags.out, std::ios::binary | std::ios::trunc);
      out.write(reinterpret_cast<const char*>(bytes.data()),
                static_cast<std::streamsize>(bytes.size()));
      out.close();
      if (!out) throw hbake::Error(hbake::ErrorCode::io, "cannot write '" + render_flags.out + "'");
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
