#include "service/job_view.hpp"

#include "bake/planner.hpp"
#include "service/store_names.hpp"

namespace hbake::service {

namespace {

// The plan as users read it (explain_plan), for the job's size; null for a record whose spec no
// longer parses.
nlohmann::json job_plan_view(const JobRecord& job) {
  if (!job.spec_error.empty()) return nullptr;
  const int width = job.input.value("width", 0), height = job.input.value("height", 0);
  return explain_plan(job.spec, job.plan, width, height);
}

}  // namespace

nlohmann::json to_api_json(JobRecord job) {
  auto or_null = [](std::string& s) {
    return s.empty() ? nlohmann::json(nullptr) : nlohmann::json(std::move(s));
  };
  for (auto& o : job.outputs)
    if (o.is_object())
      o["url"] = "/v1/jobs/" + job.id + "/outputs/" + o.value("file", std::string());
  nlohmann::json plan = job_plan_view(job);  // before job.input is moved below
  // Moved, not copied: this runs for every status poll.
  return {{"id", std::move(job.id)},
          {"state", state_name(job.state)},
          {"priority", job.priority},
          {"created_at", std::move(job.created_at)},
          {"started_at", or_null(job.started_at)},
          {"finished_at", or_null(job.finished_at)},
          {"spec", spec_json(job)},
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
          {"warnings", std::move(job.warnings)},
          {"notify", or_null(job.notify)},
          {"stages", std::move(job.stages)},
          {"error", std::move(job.error)},
          {"plan", std::move(plan)},
          {"outputs", std::move(job.outputs)}};
}

}  // namespace hbake::service
