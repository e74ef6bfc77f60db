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

namespace {

// A device's state: quarantined (after failing attempts in a row), starting, idle or busy.
std::string state_of(bool quarantined, bool ready, const std::string& job) {
  return quarantined ? "quarantined" : !ready ? "starting" : job.empty() ? "idle" : "busy";
}

}  // namespace

// This daemon's devices first, live; then those of the other daemons sharing the store, as their
// last heartbeat (at most a lease old) described them. A device is named farm-wide by its
// worker's host and its id ("host/pocl:0", `qualified_id`). Each says how many attempts it
// failed with a device error, in a row and in all, and the last such error.
void list_devices(ApiContext& ctx, httplib::Response& res) {
  const std::string me = local_worker_id();
  auto entry = [](const std::string& worker, const std::string& id, const std::string& name,
                  const std::string& kind, const std::string& state, const std::string& job,
                  int failures, long long failed, const std::string& last_error) {
    return json{{"id", id},
                {"name", name},
                {"kind", kind},
                {"state", state},
                {"job", job.empty() ? json(nullptr) : json(job)},
                {"worker", worker},
                {"qualified_id", qualified_device(worker, id)},
                {"failures_in_a_row", failures},
                {"failed_attempts", failed},
                {"last_error", last_error.empty() ? json(nullptr) : json(last_error)}};
  };
  json list = json::array();
  for (const auto& d : ctx.scheduler.devices())
    list.push_back(entry(me, d.id, d.name, d.kind, state_of(d.quarantined, d.ready, d.job), d.job,
                         d.failures, d.failed, d.last_error));
  const auto lease = ctx.options.lease.lease;
  for (const auto& w : ctx.store.workers(lease)) {
    if (w.id == me || !w.info.contains("devices") || !w.info["devices"].is_array()) continue;
    for (const auto& d : w.info["devices"]) {
      if (!d.is_object()) continue;
      const std::string job = d.value("job", std::string());
      list.push_back(entry(w.id, d.value("id", std::string()), d.value("name", std::string()),
                           d.value("kind", std::string()),
                           state_of(d.value("quarantined", false), d.value("ready", false), job),
                           job, d.value("failures_in_a_row", 0), d.value("failed_attempts", 0LL),
                           d.value("last_error", std::string())));
    }
  }
  send_json(res, 200, {{"devices", list}});
}

}  // namespace hbake::service
