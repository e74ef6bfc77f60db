// hbake fetch ID [--out DIR] [--format F]: a succeeded job's maps and job.json, downloaded
// atomically (fetch.hpp); a failed or canceled job exits as `watch` would, an unfinished one 1.
#include <memory>

#include "command.hpp"
#include "commands.hpp"
#include "fetch.hpp"

namespace hbake::client {

using detail::str;

int Commands::fetch(const FetchArgs& args) {
  const json job = api_.job(args.id);
  const std::string state = str(job, "state");
  if (state != "succeeded") {
    if (is_final_state(state)) return finish(job, "");
    console_.err << "hbake: error: job " << args.id << " is " << state
                 << ", not succeeded; follow it with `hbake watch " << args.id << "`\n";
    return kExitFailed;
  }
  const auto files = fetch_outputs(api_, job, FetchOptions{args.out_dir, args.format});
  if (options_.json) {
    json list = json::array();
    for (const auto& f : files) list.push_back(f.string());
    console_.out << json{{"id", args.id}, {"files", list}}.dump(2) << "\n";
  } else {
    for (const auto& f : files) console_.out << f.string() << "\n";
  }
  return kExitOk;
}

Command add_fetch_command(CLI::App& app) {
  auto f = std::make_shared<FetchArgs>();
  CLI::App* fetch = app.add_subcommand("fetch", "download a finished job's outputs");
  fetch->add_option("ID", f->id, "job id")->required();
  fetch->add_option("--out", f->out_dir, "folder for <map> files and job.json")
      ->capture_default_str()
      ->type_name("DIR");
  fetch->add_option("--format", f->format, "exr | png16 | tiff16 (default: as baked)")
      ->check(CLI::IsMember({"exr", "png16", "tiff16"}))
      ->type_name("F");
  return {fetch, [f](const GlobalOptions& g, const Console& console) {
            return Commands(g, console).fetch(*f);
          }};
}

}  // namespace hbake::client
