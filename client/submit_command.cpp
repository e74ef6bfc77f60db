// hbake submit HEIGHT...: one height map as a bake job (--wait follows it, --out then fetches
// it), or several, a folder or a pattern as a batch (batch.hpp), with the spec flags of the
// field table (spec/spec_flags.hpp) that `hbaked bake` has too.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <utility>

#include "batch.hpp"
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

// What a batch cannot take: no --out, one --idempotency-key or one --albedo for every map.
void check_batch_args(const SubmitArgs& args) {
  if (args.out_dir.empty())
    throw ClientError(ErrorKind::usage,
                      "--out: a batch needs --out DIR (each map into DIR/<name>/)");
  if (!args.idempotency_key.empty())
    throw ClientError(
        ErrorKind::usage,
        "--idempotency-key: a batch derives one key per map (its SHA-256 and the spec)");
  if (args.spec.albedo_file)
    throw ClientError(ErrorKind::usage,
                      "--albedo: one albedo image cannot serve a batch of height maps; submit "
                      "maps with albedo images one at a time");
}

// A batch on stderr: one line per item when it ends; on a terminal, in between, an overall bar
// with the items in flight, redrawn in place; elsewhere a "batch: N/M done" line per item.
class BatchProgress {
 public:
  BatchProgress(const Console& console, std::filesystem::path out_dir, std::size_t total,
                std::size_t width)
      : err_(console.err),
        tty_(console.err_is_tty),
        out_dir_(std::move(out_dir)),
        total_(total),
        width_(width) {}

  void update(const BatchItem& item) {
    const bool final =
        item.cached || item.state == "error" || (is_final_state(item.state) && item.seconds > 0);
    if (!final) {
      const int pct = item.progress.fraction ? static_cast<int>(*item.progress.fraction * 100) : 0;
      const auto it = running_.find(item.name);
      if (item.state == "running" && (it == running_.end() || it->second != pct)) {
        running_[item.name] = pct;
        if (tty_) bar();
      }
      return;
    }
    running_.erase(item.name);
    ++finished_;
    bad_ += item.state != "succeeded";
    if (tty_) err_ << "\r\x1b[K";
    err_ << ended_line(item) << "\n";
    if (tty_)
      bar();
    else
      err_ << "batch: " << finished_ << "/" << total_ << " done" << not_succeeded() << "\n";
  }

 private:
  std::string not_succeeded() const {
    return bad_ ? ", " + std::to_string(bad_) + " not succeeded" : "";
  }

  // "<name padded>  succeeded 12.3 s  job <id>[: <error>]"
  std::string ended_line(const BatchItem& item) const {
    std::string line =
        item.cached ? "succeeded (already in " + (out_dir_ / item.name).string() + ")" : item.state;
    if (!item.cached) {
      char secs[32];
      std::snprintf(secs, sizeof secs, " %.1f s", item.seconds);
      line += secs;
    }
    if (!item.job_id.empty()) line += "  job " + item.job_id;
    if (!item.error.empty()) line += ": " + item.error;
    std::string name = item.name;
    name.resize(width_, ' ');
    return name + "  " + line;
  }

  void bar() {
    const int cells = 30;
    const int full = total_ ? static_cast<int>(cells * finished_ / total_) : cells;
    err_ << "\r[" << std::string(static_cast<std::size_t>(full), '#')
         << std::string(static_cast<std::size_t>(cells - full), '.') << "] " << finished_ << "/"
         << total_ << " done" << not_succeeded();
    for (const auto& [name, pct] : running_) err_ << "  " << name << " " << pct << "%";
    err_ << "\x1b[K" << std::flush;
  }

  std::ostream& err_;
  bool tty_;
  std::filesystem::path out_dir_;
  std::size_t total_, width_;
  std::size_t finished_ = 0, bad_ = 0;
  std::map<std::string, int> running_;  // name -> percent, of the items in flight
};

// The batch's summary on `out`: a table, or with `as_json` one object per map.
void print_summary(std::ostream& out, const std::vector<BatchItem>& items, std::size_t width,
                   bool as_json) {
  if (as_json) {
    json list = json::array();
    for (const auto& i : items)
      list.push_back({{"name", i.name},
                      {"file", i.file.string()},
                      {"state", i.state},
                      {"job", i.job_id.empty() ? json() : json(i.job_id)},
                      {"seconds", i.seconds},
                      {"cached", i.cached},
                      {"error", i.error.empty() ? json() : json(i.error)}});
    out << list.dump(2) << "\n";
    return;
  }
  char row[512];
  std::snprintf(row, sizeof row, "%-*s  %-10s %8s  %s\n", static_cast<int>(width), "NAME", "STATE",
                "SECONDS", "ERROR");
  out << row;
  for (const auto& i : items) {
    std::snprintf(row, sizeof row, "%-*s  %-10s %8.1f  %s\n", static_cast<int>(width),
                  i.name.c_str(), (i.cached ? "done" : i.state).c_str(), i.seconds,
                  i.error.c_str());
    out << row;
  }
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

int Commands::batch(const SubmitArgs& args, const json& spec) {
  check_batch_args(args);
  const auto files = expand_batch_inputs(args.heights);
  BatchOptions options{args.out_dir, args.jobs > 0 ? args.jobs : 4, options_.wait};
  std::size_t width = 4;
  for (const auto& n : batch_names(files)) width = std::max(width, n.size());
  BatchProgress progress(console_, options.out_dir, files.size(), width);
  const auto items = run_batch(options_.client, files, spec, options,
                               [&](const BatchItem& item) { progress.update(item); });
  if (console_.err_is_tty) console_.err << "\n";
  print_summary(console_.out, items, width, options_.json);
  const bool all_ok = std::all_of(items.begin(), items.end(),
                                  [](const BatchItem& i) { return i.state == "succeeded"; });
  return all_ok ? kExitOk : kExitFailed;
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
  submit->add_flag("--wait", s->wait, "follow the job to its end; exit code from its state");
  submit
      ->add_option("--out", s->out_dir,
                   "with --wait: fetch the outputs and job.json into DIR; a batch: DIR/<name>/")
      ->type_name("DIR");
  submit->add_option("--jobs", s->jobs, "a batch's jobs in flight (default 4; makes a batch)")
      ->check(CLI::PositiveNumber)
      ->type_name("N");
  return {submit, [s](const GlobalOptions& g, const Console& console) {
            return run_submit(*s, g, console);
          }};
}

}  // namespace hbake::client
