// hbake watch ID [--out DIR]: follows a job to its end (progress on stderr), as `submit --wait`
// does; the exit code is the job's final state's.
#include <memory>

#include "command.hpp"
#include "commands.hpp"

namespace hbake::client {

int Commands::watch(const std::string& id, const std::string& out_dir) {
  json job;
  {
    ProgressReporter progress(console_.err, console_.err_is_tty);
    job = wait_for_job(api_, id, options_.wait, [&](const JobView& v) { progress.update(v); });
  }
  return finish(job, out_dir);
}

namespace {

struct WatchArgs {
  std::string id;
  std::string out_dir;  // on success fetch the outputs here
};

}  // namespace

Command add_watch_command(CLI::App& app) {
  auto w = std::make_shared<WatchArgs>();
  CLI::App* watch = app.add_subcommand("watch", "follow a job to its end (progress on stderr)");
  watch->add_option("ID", w->id, "job id")->required();
  watch->add_option("--out", w->out_dir, "on success fetch the outputs and job.json into DIR")
      ->type_name("DIR");
  return {watch, [w](const GlobalOptions& g, const Console& console) {
            return Commands(g, console).watch(w->id, w->out_dir);
          }};
}

}  // namespace hbake::client
