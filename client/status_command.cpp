// hbake status ID: one job, as the server reports it (state, progress, device, error, outputs).
#include <memory>

#include "command.hpp"
#include "commands.hpp"

namespace hbake::client {

using detail::progress_text;
using detail::str;
using detail::with_field;

int Commands::status(const std::string& id) {
  const json job = api_.job(id);
  if (options_.json) {
    console_.out << job.dump(2) << "\n";
    return kExitOk;
  }
  std::ostream& o = console_.out;
  o << "id        " << str(job, "id") << "\n";
  o << "state     " << str(job, "state") << "\n";
  if (const std::string p = progress_text(job); !p.empty()) o << "progress  " << p << "\n";
  if (job.contains("priority")) o << "priority  " << job["priority"].dump() << "\n";
  if (!str(job, "device").empty()) o << "device    " << str(job, "device") << "\n";
  if (job.contains("input") && job["input"].is_object()) {
    const std::string channel = str(job["input"], "channel");
    o << "input     " << str(job["input"], "filename")
      << (channel.empty() ? "" : " (channel " + channel + ")") << "\n";
  }
  if (job.contains("warnings") && job["warnings"].is_array())
    for (const json& w : job["warnings"])
      if (w.is_string()) o << "warning   " << w.get<std::string>() << "\n";
  o << "created   " << str(job, "created_at") << "\n";
  if (!str(job, "finished_at").empty()) o << "finished  " << str(job, "finished_at") << "\n";
  if (job.contains("error") && job["error"].is_object())
    o << "error     " << with_field(str(job["error"], "field"), str(job["error"], "message"))
      << " (" << str(job["error"], "code") << ")\n";
  if (job.contains("outputs") && job["outputs"].is_array())
    for (const json& out : job["outputs"])
      o << "output    " << str(out, "file") << " (" << out.value("bytes", json()).dump()
        << " bytes)\n";
  return kExitOk;
}

Command add_status_command(CLI::App& app) {
  auto id = std::make_shared<std::string>();
  CLI::App* status = app.add_subcommand("status", "show a job");
  status->add_option("ID", *id, "job id")->required();
  return {status, [id](const GlobalOptions& g, const Console& console) {
            return Commands(g, console).status(*id);
          }};
}

}  // namespace hbake::client
