// hbake cancel ID: cancels a queued or running job (a finished one: 409 conflict, exit 2).
#include <memory>

#include "command.hpp"
#include "commands.hpp"

namespace hbake::client {

using detail::str;

int Commands::cancel(const std::string& id) {
  const json job = api_.cancel(id);
  if (options_.json)
    console_.out << job.dump(2) << "\n";
  else
    console_.out << str(job, "id") << " " << str(job, "state") << "\n";
  return kExitOk;
}

Command add_cancel_command(CLI::App& app) {
  auto id = std::make_shared<std::string>();
  CLI::App* cancel = app.add_subcommand("cancel", "cancel a queued or running job");
  cancel->add_option("ID", *id, "job id")->required();
  return {cancel, [id](const GlobalOptions& g, const Console& console) {
            return Commands(g, console).cancel(*id);
          }};
}

}  // namespace hbake::client
