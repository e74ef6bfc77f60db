// GET /v1/devices: the devices of this daemon and of its farm.
#include <httplib.h>

#include <chrono>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "service/api_errors.hpp"
#include "service/api_handlers.hpp"

namespace hbake::service {

using nlohmann::json;

// This daemon's devices first, live; then those of the other daemons sharing the store, as their
// last heartbeat (at most a lease old) described them. A device is named farm-wide by its
// worker's host and its id ("host/pocl:0", `qualified_id`).
void list_devices(ApiContext& ctx, httplib::Response& res) {
  const std::string me = local_worker_id();
  auto entry = [](const std::string& worker, const std::string& id, const std::string& name,
                  const std::string& kind, const std::string& state, const std::string& job) {
    return json{{"id", id},
                {"name", name},
                {"kind", kind},
                {"state", state},
                {"job", job.empty() ? json(nullptr) : json(job)},
                {"worker", worker},
                {"qualified_id", qualified_device(worker, id)}};
  };
  json list = json::array();
  for (const auto& d : ctx.scheduler.devices())
    list.push_back(entry(me, d.id, d.name, d.kind,
                         !d.ready        ? "starting"
                         : d.job.empty() ? "idle"
                                         : "busy",
                         d.job));
  const auto lease = ctx.options.lease.lease;
  for (const auto& w : ctx.store.workers(lease)) {
    if (w.id == me || !w.info.contains("devices") || !w.info["devices"].is_array()) continue;
    for (const auto& d : w.info["devices"]) {
      if (!d.is_object()) continue;
      const std::string job = d.value("job", std::string());
      list.push_back(entry(w.id, d.value("id", std::string()), d.value("name", std::string()),
                           d.value("kind", std::string()),
                           !d.value("ready", false) ? "starting"
                           : job.empty()            ? "idle"
                                                    : "busy",
                           job));
    }
  }
  send_json(res, 200, {{"devices", list}});
}

}  // namespace hbake::service
