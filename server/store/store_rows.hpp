// What both job stores (SQLite, PostgreSQL) share about a row of their `jobs` table: the columns
// a record is read from, in order, and how a row becomes a JobRecord. A backend's row type gives
// text(col), integer(col) and real(col).
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "bake/plan_json.hpp"
#include "store/job.hpp"

namespace hbake::store::rows {

constexpr const char* kColumns =
    "id, state, priority, seq, created_at, started_at, finished_at, spec, device_constraint, "
    "input, progress, stage, eta, device, attempts, stages, outputs, error, idem_key, "
    "request_hash, owner, tenant, rev, plan, warnings, notify";

// A row as read under the store's lock: the JSON columns still text, parsed once the lock is
// released (parsing them is most of a status poll's time in the store).
struct RawRow {
  JobRecord job;
  std::string spec, input, stages, outputs, error, plan, warnings;

  JobRecord parse() && {
    load_typed_job(job, nlohmann::json::parse(spec), nlohmann::json::parse(plan));
    job.input = nlohmann::json::parse(input);
    job.stages = nlohmann::json::parse(stages);
    job.outputs = nlohmann::json::parse(outputs);
    job.error = nlohmann::json::parse(error);
    job.warnings = nlohmann::json::parse(warnings);
    if (!job.warnings.is_array()) job.warnings = nlohmann::json::array();
    return std::move(job);
  }
};

// The spec and plan columns as a record writes them (load_typed_job reads them back).
inline std::string spec_text(const JobRecord& job) {
  return spec_json(job).dump();
}
inline std::string plan_text(const JobRecord& job) {
  return plan_to_json(job.plan).dump();
}

template <class Row>
RawRow read_raw(const Row& s) {
  RawRow r;
  JobRecord& j = r.job;
  j.id = s.text(0);
  j.state = parse_state(s.text(1)).value_or(JobState::failed);
  j.priority = static_cast<int>(s.integer(2));
  j.seq = s.integer(3);
  j.created_at = s.text(4);
  j.started_at = s.text(5);
  j.finished_at = s.text(6);
  r.spec = s.text(7);
  j.device_constraint = s.text(8);
  r.input = s.text(9);
  j.progress = s.real(10);
  j.stage = s.text(11);
  j.eta_seconds = s.real(12);
  j.device = s.text(13);
  j.attempts = static_cast<int>(s.integer(14));
  r.stages = s.text(15);
  r.outputs = s.text(16);
  r.error = s.text(17);
  j.idempotency_key = s.text(18);
  j.request_hash = s.text(19);
  j.owner = s.text(20);
  j.tenant = s.text(21);
  j.revision = s.integer(22);
  r.plan = s.text(23);
  r.warnings = s.text(24);
  j.notify = s.text(25);
  return r;
}

template <class Row>
JobRecord read_row(const Row& s) {
  return read_raw(s).parse();
}

// Rows read under the lock, parsed after it.
inline std::vector<JobRecord> parse_all(std::vector<RawRow> rows) {
  std::vector<JobRecord> out;
  out.reserve(rows.size());
  for (auto& r : rows) out.push_back(std::move(r).parse());
  return out;
}

// counts()' answer before the rows are read: every state, at 0.
inline std::map<JobState, std::int64_t> zero_counts() {
  std::map<JobState, std::int64_t> out;
  for (JobState s : {JobState::queued, JobState::running, JobState::succeeded, JobState::failed,
                     JobState::canceled})
    out[s] = 0;
  return out;
}

// The last failed store call, which health() reports for `memory` after it (/readyz then says
// why the store is not ready). Used under the store's lock.
class ErrorMemory {
 public:
  void remember(const char* what) {
    last_ = what;
    at_ = std::chrono::steady_clock::now();
  }
  // The store is back (a PostgreSQL connection re-established): what failed before is moot.
  void forget() { last_.clear(); }
  // "" when no call failed within `memory`.
  std::string recent(std::chrono::seconds memory) const {
    if (last_.empty() || std::chrono::steady_clock::now() - at_ >= memory) return "";
    return "last store call failed: " + last_;
  }

 private:
  std::string last_;
  std::chrono::steady_clock::time_point at_;
};

}  // namespace hbake::store::rows
