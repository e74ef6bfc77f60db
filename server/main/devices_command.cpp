// hbaked devices: the OpenCL devices this machine offers, as text or JSON.
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "cl/devices.hpp"
#include "main/command.hpp"

namespace hbake::daemon {
namespace {

int run_devices(bool json) {
  const auto devices = cl::list_devices();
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

}  // namespace

Command add_devices_command(CLI::App& app) {
  auto json = std::make_shared<bool>(false);
  CLI::App* devices = app.add_subcommand("devices", "list OpenCL devices");
  devices->add_flag("--json", *json, "machine-readable output");
  return {devices, [json] { return run_devices(*json); }};
}

}  // namespace hbake::daemon
