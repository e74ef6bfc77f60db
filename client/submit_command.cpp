// hbake submit HEIGHT...: one height map as a bake job (--wait follows it, --out then fetches
// it), or several, a folder or a pattern as a batch (batch.hpp, batch_command.cpp), with the spec
// flags of the field table (spec/spec_flags.hpp) that `hbaked bake` has too.
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>

#include "command.hpp"
#include "commands.hpp"

namespace hbake::client {
namespace {

using detail::str;

std::string read_file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ClientError(ErrorKind::usage, "cannot open height map '" + path + "'");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

bool is_batch(const SubmitArgs& args) {
  if (args.heights.size() != 1 || args.jobs > 0) return true;
  std::error_code ec;
  const std::string& h = args.heights[0];
  return std::filesystem::is_directory(h, ec) ||
         (h.find_first_of("*?[") != std::string::npos && !std::filesystem::exists(h, ec));
}

int Commands::submit(const SubmitArgs& args) {
  SubmitRequest req;
  try {
    req.spec = cli::spec_from_flags(args.spec);
  } catch (const cli::SpecFileError& e) {
    throw ClientError(ErrorKind::usage, e.what());
  }
  if (is_batch(args)) return batch(args, req.spec);
  const std::string& height = args.heights.at(0);
  req.height_bytes = read_file_bytes(height);
  req.height_filename = std::filesystem::path(height).filename().string();
  if (args.spec.albedo_file) {
    req.albedo_bytes = read_file_bytes(*args.spec.albedo_file);
    req.albedo_filename = std::filesystem::path(*args.spec.albedo_file).filename().string();
  }
  req.idempotency_key = args.idempotency_key;
  req.notify = args.notify;
  const json job = api_.submit(req);
  const std::string id = str(job, "id");
  if (id.empty()) throw ClientError(ErrorKind::protocol, "the server's job has no id");
  if (!args.wait) {
    if (options_.json)
      console_.out << job.dump(2) << "\n";
    else
      console_.out << id << "\n";
    return kExitOk;
  }
  if (!options_.json) console_.out << id << "\n" << std::flush;
  return watch(id, args.out_dir);
}

namespace {

// One map's --out without --wait is refused first, before --server is even looked at.
int run_submit(const SubmitArgs& s, const GlobalOptions& g, const Console& console) {
  if (!is_batch(s) && !s.wait && !s.out_dir.empty()) {
    console.err << "hbake: error: --out: needs --wait (or use `hbake fetch ID --out DIR`)\n";
    return kExitUsage;
  }
  return Commands(g, console).submit(s);
}

}  // namespace

Command add_submit_command(CLI::App& app) {
  auto s = std::make_shared<SubmitArgs>();
  CLI::App* submit = app.add_subcommand("submit", "submit a height map as a bake job");
  submit
      ->add_option("HEIGHT", s->heights,
                   "height map file (PNG, TIFF, EXR, ...); several files, a folder or a quoted "
                   "pattern make a batch: each into --out DIR/<name>/, resumable")
      ->required();
  cli::add_spec_flags(*submit, s->spec);
  submit
      ->add_option("--idempotency-key", s->idempotency_key,
                   "resubmitting with the same key returns the first job")
      ->type_name("KEY");
  submit
      ->add_option("--notify", s->notify,
                   "a URL the server POSTs each job to when it ends (signed; the server's "
                   "--notify-allow must name its host)")
      ->type_name("URL");
  submit->add_flag("--wait", s->wait, "follow the job to its end; exit code from its state");
  submit
      ->add_option("--out", s->out_dir,
                   "with --wait: fetch the outputs and job.json into DIR; a batch: DIR/<name>/")
      ->type_name("DIR");
  submit->add_option("--jobs", s->jobs, "a batch's jobs in flight (default 4; makes a batch)")
      ->check(CLI::PositiveNumber)
      ->type_name("N");
  submit->add_flag("--keep-running", s->keep_running,
                   "a batch stopped by Ctrl-C leaves its jobs in flight on the server (default: "
                   "cancels them); the rerun takes them up");
  return {submit, [s](const GlobalOptions& g, const Console& console) {
            return run_submit(*s, g, console);
          }};
}

}  // namespace hbake::client
