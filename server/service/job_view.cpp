#include "service/job_view.hpp"

#include "service/store_names.hpp"

namespace hbake::service {

nlohmann::json to_api_json(JobRecord job) {
  auto or_null = [](std::string& s) {
    return s.empty() ? nlohmann::json(nullptr) : nlohmann::json(std::move(s));
  };
  for (auto& o : job.outputs)
    if (o.is_object())
      o["url"] = "/v1/jobs/" + job.id + "/outputs/" + o.value("file", std::string());
  // Moved, not copied: this runs for every status poll.
  return {{"id", std::move(job.id)},
          {"state", state_name(job.state)},
          {"priority", job.priority},
          {"created_at", std::move(job.created_at)},
          {"started_at", or_null(job.started_at)},
          {"finished_at", or_null(job.finished_at)},
          {"spec", std::move(job.spec)},
          {"input", std::move(job.input)},
          {"progress",
           {{"fraction", job.progress},
            {"stage", or_null(job.stage)},
            {"eta_seconds",
             job.eta_seconds < 0 ? nlohmann::json(nullptr) : nlohmann::json(job.eta_seconds)}}},
          {"device", or_null(job.device)},
          {"worker",
           job.owner.empty() ? nlohmann::json(nullptr) : nlohmann::json(worker_of(job.owner))},
          {"attempts", job.attempts},
          {"tenant", std::move(job.tenant)},
          {"stages", std::move(job.stages)},
          {"error", std::move(job.error)},
          {"plan", std::move(job.plan)},
          {"outputs", std::move(job.outputs)}};
}

}  // namespace hbake::service
