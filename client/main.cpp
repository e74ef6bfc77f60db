// hbake: the bake service's command-line client. Thin: parse flags (CLI11), run one command,
// return its exit code (client/README.md lists them).
#include <unistd.h>

#include <CLI/CLI.hpp>

#include <iostream>

#include "commands.hpp"

int main(int argc, char** argv) {
  using namespace hbake::client;
  CLI::App app{"hbake: client of the hbake bake service (hbaked serve)"};
  app.require_subcommand(1);
  app.fallthrough();  // global flags work before or after the command
  app.footer(
      "Global options go before or after the command: --server URL (env HBAKE_SERVER),\n"
      "--token TOKEN (env HBAKE_TOKEN), --ca-cert FILE (env HBAKE_CA_CERT), --json.\n"
      "Exit codes: 0 done, 1 job failed or server error, 2 usage or request refused (4xx),\n"
      "3 server unreachable, 4 job canceled.");

  GlobalOptions g;
  app.add_option("--server", g.client.server, "service URL")
      ->type_name("URL")
      ->envname("HBAKE_SERVER")
      ->capture_default_str();
  app.add_option("--token", g.client.token, "bearer token, sent as Authorization: Bearer")
      ->type_name("TOKEN")
      ->envname("HBAKE_TOKEN");
  app.add_option("--ca-cert", g.client.ca_cert,
                 "PEM file of the CA an https:// server's certificate is checked against")
      ->type_name("FILE")
      ->envname("HBAKE_CA_CERT")
      ->check(CLI::ExistingFile);
  app.add_flag("--json", g.json, "print the server's JSON on stdout (for scripts)");

  SubmitArgs s;
  CLI::App* submit = app.add_subcommand("submit", "submit a height map as a bake job");
  submit
      ->add_option("HEIGHT", s.heights,
                   "height map file (PNG, TIFF, EXR, ...); several files, a folder or a quoted "
                   "pattern make a batch: each into --out DIR/<name>/, resumable")
      ->required();
  hbake::cli::add_spec_flags(*submit, s.spec);
  submit
      ->add_option("--idempotency-key", s.idempotency_key,
                   "resubmitting with the same key returns the first job")
      ->type_name("KEY");
  submit->add_flag("--wait", s.wait, "follow the job to its end; exit code from its state");
  submit
      ->add_option("--out", s.out_dir,
                   "with --wait: fetch the outputs and job.json into DIR; a batch: DIR/<name>/")
      ->type_name("DIR");
  submit->add_option("--jobs", s.jobs, "a batch's jobs in flight (default 4; makes a batch)")
      ->check(CLI::PositiveNumber)
      ->type_name("N");

  std::string id;
  CLI::App* status = app.add_subcommand("status", "show a job");
  status->add_option("ID", id, "job id")->required();

  std::string watch_out;
  CLI::App* watch = app.add_subcommand("watch", "follow a job to its end (progress on stderr)");
  watch->add_option("ID", id, "job id")->required();
  watch->add_option("--out", watch_out, "on success fetch the outputs and job.json into DIR")
      ->type_name("DIR");

  FetchArgs f;
  CLI::App* fetch = app.add_subcommand("fetch", "download a finished job's outputs");
  fetch->add_option("ID", f.id, "job id")->required();
  fetch->add_option("--out", f.out_dir, "folder for <map> files and job.json")
      ->capture_default_str()
      ->type_name("DIR");
  fetch->add_option("--format", f.format, "exr | png16 | tiff16 (default: as baked)")
      ->check(CLI::IsMember({"exr", "png16", "tiff16"}))
      ->type_name("F");

  CLI::App* cancel = app.add_subcommand("cancel", "cancel a queued or running job");
  cancel->add_option("ID", id, "job id")->required();

  ListQuery q;
  CLI::App* list = app.add_subcommand("list", "list jobs, newest first");
  list->add_option("--state", q.state, "queued | running | succeeded | failed | canceled")
      ->type_name("S");
  list->add_option("--limit", q.limit, "1-500 (server default 50)")->type_name("N");
  list->add_option("--page-token", q.page_token, "continue a previous listing")->type_name("TOKEN");

  CLI::App* devices = app.add_subcommand("devices", "list the server's devices");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  if (submit->parsed() && !is_batch(s) && !s.wait && !s.out_dir.empty()) {
    std::cerr << "hbake: error: --out: needs --wait (or use `hbake fetch ID --out DIR`)\n";
    return kExitUsage;
  }

  return run_guarded(std::cerr, [&] {
    Commands c(g, Console{std::cout, std::cerr, ::isatty(STDERR_FILENO) == 1});
    if (submit->parsed()) return c.submit(s);
    if (status->parsed()) return c.status(id);
    if (watch->parsed()) return c.watch(id, watch_out);
    if (fetch->parsed()) return c.fetch(f);
    if (cancel->parsed()) return c.cancel(id);
    if (list->parsed()) return c.list(q);
    if (devices->parsed()) return c.devices();
    return static_cast<int>(kExitUsage);
  });
}
