// hbaked devices: the OpenCL devices this machine offers, as text or JSON; with --check, whether
// each can bake (a small bake of the default spec on it) and, if not, why.
#include <chrono>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bake/engine.hpp"
#include "bake/spec.hpp"
#include "cl/devices.hpp"
#include "common/error.hpp"
#include "common/height_field.hpp"
#include "main/command.hpp"

namespace hbake::daemon {
namespace {

struct Check {
  bool usable = false;
  double seconds = 0;
  std::string error;  // why not
};

// A 128 x 128 bake of the default spec on `id`: what a job's first bake would do.
Check check_device(const std::string& id) {
  HeightField field{128, 128, std::vector<float>(128 * 128)};
  for (std::size_t i = 0; i < field.values.size(); ++i)
    field.values[i] = static_cast<float>((i * 37 + i / 128 * 11) % 23) / 23.0f;
  Check c;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    Engine engine(id);
    engine.bake(field, parse_spec(nlohmann::json::object()));
    c.usable = true;
  } catch (const Error& e) {
    c.error = std::string(error_code_name(e.code())) + ": " + printable(e.what());
  } catch (const std::exception& e) {
    c.error = std::string("internal: ") + printable(e.what());
  }
  c.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return c;
}

std::string check_text(const Check& c) {
  std::ostringstream o;
  o.precision(2);
  o << std::fixed;
  if (c.usable)
    o << "usable: baked 128x128 in " << c.seconds << " s";
  else
    o << "unusable: " << c.error;
  return o.str();
}

// Exit status: 0; with --check, 1 when a device cannot bake.
int run_devices(bool json, bool check) {
  const auto devices = cl::list_devices();
  bool all_usable = true;
  nlohmann::json list = nlohmann::json::array();
  if (!json && devices.empty()) std::cout << "no OpenCL devices found\n";
  for (const auto& d : devices) {
    const std::optional<Check> c = check ? std::optional<Check>(check_device(d.id)) : std::nullopt;
    all_usable = all_usable && (!c || c->usable);
    if (json) {
      nlohmann::json e = {{"id", d.id},
                          {"name", d.name},
                          {"kind", d.kind},
                          {"platform", d.platform},
                          {"version", d.version},
                          {"driver_version", d.driver_version},
                          {"compute_units", d.compute_units},
                          {"global_memory_bytes", d.global_memory_bytes},
                          {"max_allocation_bytes", d.max_allocation_bytes}};
      if (c)
        e["check"] = c->usable ? nlohmann::json{{"usable", true}, {"seconds", c->seconds}}
                               : nlohmann::json{{"usable", false}, {"error", c->error}};
      list.push_back(e);
      continue;
    }
    std::cout << d.id << "\t" << d.kind << "\t" << d.name << " (" << d.platform << ", "
              << d.compute_units << " compute units, " << (d.global_memory_bytes >> 20) << " MiB)";
    if (c) std::cout << "\t" << check_text(*c);
    std::cout << "\n";
  }
  if (json) std::cout << list.dump(2) << "\n";
  return all_usable ? 0 : 1;
}

}  // namespace

Command add_devices_command(CLI::App& app) {
  auto json = std::make_shared<bool>(false);
  auto check = std::make_shared<bool>(false);
  CLI::App* devices = app.add_subcommand("devices", "list OpenCL devices");
  devices->add_flag("--json", *json, "machine-readable output");
  devices->add_flag("--check", *check,
                    "bake a small map on each device and say whether it is usable, and if not "
                    "why (exit status 1 when one is not)");
  return {devices, [json, check] { return run_devices(*json, *check); }};
}

}  // namespace hbake::daemon
