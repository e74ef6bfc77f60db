// hbake submit DIR/ | FILE... | 'PATTERN' --out DIR: the batch's face (batch.hpp runs it): the
// progress on stderr, the summary table or JSON on stdout, and Ctrl-C, which stops the batch,
// cancels its jobs in flight (unless --keep-running) and says how to resume.
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <map>
#include <utility>

#include "batch.hpp"
#include "commands.hpp"

namespace hbake::client {
namespace {

// The exit code of a batch stopped by Ctrl-C: the shell's for a process ended by SIGINT.
constexpr int kExitInterrupted = 128 + SIGINT;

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

// While alive, SIGINT sets flag() instead of ending the process. The handler is reset by the
// first signal (SA_RESETHAND), so a second Ctrl-C ends a batch that is slow to stop; calls it
// interrupts are restarted (SA_RESTART), so an upload or download in flight is not broken by it.
class InterruptFlag {
 public:
  InterruptFlag() {
    flag_ = false;
    struct sigaction sa {};
    sa.sa_handler = [](int) { flag_ = true; };
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESETHAND | SA_RESTART;
    ::sigaction(SIGINT, &sa, &previous_);
  }
  ~InterruptFlag() { ::sigaction(SIGINT, &previous_, nullptr); }
  InterruptFlag(const InterruptFlag&) = delete;
  InterruptFlag& operator=(const InterruptFlag&) = delete;

  const std::atomic<bool>* flag() const { return &flag_; }

 private:
  static_assert(std::atomic<bool>::is_always_lock_free, "set from a signal handler");
  static inline std::atomic<bool> flag_{false};  // a handler reaches only statics
  struct sigaction previous_ {};
};

std::string seconds_text(const std::optional<double>& s) {
  if (!s) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", *s);
  return buf;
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
    if (!item.ended) {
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

  // "<name padded>  succeeded  baked 12.3 s  job <id>[: <error>]", or for a skipped item
  // "<name padded>  succeeded  skipped (already in DIR/<name>)".
  std::string ended_line(const BatchItem& item) const {
    std::string line = item.state;
    if (item.obtained == kSkipped)
      line += "  skipped (already in " + (out_dir_ / item.name).string() + ")";
    else if (!item.obtained.empty())
      line += "  " + item.obtained +
              (item.bake_seconds ? " " + seconds_text(item.bake_seconds) + " s" : "");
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
    for (const auto& entry : running_) err_ << "  " << entry.first << " " << entry.second << "%";
    err_ << "\x1b[K" << std::flush;
  }

  std::ostream& err_;
  bool tty_;
  std::filesystem::path out_dir_;
  std::size_t total_, width_;
  std::size_t finished_ = 0, bad_ = 0;
  std::map<std::string, int> running_;  // name -> percent, of the items in flight
};

std::size_t count_state(const std::vector<BatchItem>& items, const std::string& state) {
  return static_cast<std::size_t>(std::count_if(
      items.begin(), items.end(), [&](const BatchItem& i) { return i.state == state; }));
}

// "10 maps: 9 succeeded, 1 failed; 5 baked, 2 reattached, 3 skipped; 12.3 s baking"
std::string totals_line(const std::vector<BatchItem>& items) {
  std::string line = std::to_string(items.size()) + (items.size() == 1 ? " map:" : " maps:");
  std::string sep = " ";
  for (const char* state :
       {"succeeded", "failed", "canceled", "error", "running", "queued", "pending"})
    if (const std::size_t n = count_state(items, state)) {
      line += sep + std::to_string(n) + " " + state;
      sep = ", ";
    }
  sep = "; ";
  for (const char* how : {kBaked, kReattached, kSkipped}) {
    const auto n = std::count_if(items.begin(), items.end(),
                                 [&](const BatchItem& i) { return i.obtained == how; });
    if (n) {
      line += sep + std::to_string(n) + " " + how;
      sep = ", ";
    }
  }
  double baking = 0.0;
  for (const auto& i : items) baking += i.bake_seconds.value_or(0.0);
  return line + "; " + seconds_text(baking) + " s baking";
}

// The batch's summary on `out`: a table and its totals line, or with `as_json` one object per
// map with the same fields.
void print_summary(std::ostream& out, const std::vector<BatchItem>& items, std::size_t width,
                   bool as_json) {
  auto or_null = [](const std::string& s) { return s.empty() ? json() : json(s); };
  if (as_json) {
    json list = json::array();
    for (const auto& i : items)
      list.push_back({{"name", i.name},
                      {"file", i.file.string()},
                      {"state", i.state},
                      {"obtained", or_null(i.obtained)},
                      {"job", or_null(i.job_id)},
                      {"bake_seconds", i.bake_seconds ? json(*i.bake_seconds) : json()},
                      {"seconds", i.seconds},
                      {"cached", i.obtained == kSkipped},
                      {"error", or_null(i.error)}});
    out << list.dump(2) << "\n";
    return;
  }
  const int w = static_cast<int>(width);
  auto row = [&](const std::string& name, const std::string& state, const std::string& obtained,
                 const std::string& bake, const std::string& error) {
    char line[512];
    std::snprintf(line, sizeof line, "%-*s  %-10s %-10s %7s  ", w, name.c_str(), state.c_str(),
                  obtained.c_str(), bake.c_str());
    std::string text = line + error;
    text.erase(text.find_last_not_of(' ') + 1);
    out << text << "\n";
  };
  row("NAME", "STATE", "OBTAINED", "BAKE_S", "ERROR");
  for (const auto& i : items)
    row(i.name, i.state, i.obtained.empty() ? "-" : i.obtained, seconds_text(i.bake_seconds),
        i.error);
  out << totals_line(items) << "\n";
}

// After Ctrl-C, on stderr: how far the batch got, how to go on, and what became of its jobs.
std::string resume_line(const std::vector<BatchItem>& items, bool keep_running) {
  std::size_t in_flight = 0, canceled = 0;
  for (const auto& i : items) {
    in_flight += i.state == "queued" || i.state == "running";
    canceled += i.state == "canceled" && i.error.rfind("interrupted", 0) == 0;
  }
  std::string line = "hbake: interrupted: " + std::to_string(count_state(items, "succeeded")) +
                     "/" + std::to_string(items.size()) +
                     " done \u2014 run the same command to resume";
  if (canceled) line += "; " + std::to_string(canceled) + " jobs in flight canceled";
  if (in_flight)
    line += "; " + std::to_string(in_flight) +
            (keep_running ? " jobs left on the server (--keep-running), the rerun takes them up"
                          : " jobs still stopping on the server");
  return line;
}

}  // namespace

int Commands::batch(const SubmitArgs& args, const json& spec) {
  check_batch_args(args);
  const auto files = expand_batch_inputs(args.heights);
  const InterruptFlag interrupt;
  BatchOptions options{args.out_dir, args.jobs > 0 ? args.jobs : 4, options_.wait,
                       args.keep_running, args.notify};
  options.wait.stop = interrupt.flag();
  std::size_t width = 4;
  for (const auto& n : batch_names(files)) width = std::max(width, n.size());
  BatchProgress progress(console_, options.out_dir, files.size(), width);
  const auto items = run_batch(options_.client, files, spec, options,
                               [&](const BatchItem& item) { progress.update(item); });
  if (console_.err_is_tty) console_.err << "\n";
  print_summary(console_.out, items, width, options_.json);
  if (*interrupt.flag()) {
    console_.out << std::flush;
    console_.err << resume_line(items, args.keep_running) << "\n";
    return kExitInterrupted;
  }
  const bool all_ok = std::all_of(items.begin(), items.end(),
                                  [](const BatchItem& i) { return i.state == "succeeded"; });
  return all_ok ? kExitOk : kExitFailed;
}

}  // namespace hbake::client
