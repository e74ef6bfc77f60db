// hbake devices: the server's devices, idle or busy, one a line (id, kind, state, name, job).
#include "command.hpp"
#include "commands.hpp"

namespace hbake::client {

using detail::str;

int Commands::devices() {
  const json d = api_.devices();
  if (options_.json) {
    console_.out << d.dump(2) << "\n";
    return kExitOk;
  }
  if (!d.contains("devices") || !d["devices"].is_array() || d["devices"].empty()) {
    console_.out << "no devices\n";
    return kExitOk;
  }
  for (const json& dev : d["devices"]) {
    // A farm's devices by their farm-wide name (host/id); a daemon from before farms: its id.
    const std::string id =
        str(dev, "qualified_id").empty() ? str(dev, "id") : str(dev, "qualified_id");
    console_.out << id << "\t" << str(dev, "kind") << "\t" << str(dev, "state") << "\t"
                 << str(dev, "name");
    if (!str(dev, "job").empty()) console_.out << "\tjob " << str(dev, "job");
    console_.out << "\n";
  }
  return kExitOk;
}

Command add_devices_command(CLI::App& app) {
  CLI::App* devices = app.add_subcommand("devices", "list the server's devices");
  return {devices, [](const GlobalOptions& g, const Console& console) {
            return Commands(g, console).devices();
          }};
}

}  // namespace hbake::client
