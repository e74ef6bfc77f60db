// A job record as the store keeps it and the API shows it (docs/api.md).
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "bake/plan.hpp"
#include "bake/spec.hpp"

namespace hbake::store {

enum class JobState { queued, running, succeeded, failed, canceled };

const char* state_name(JobState s);
std::optional<JobState> parse_state(const std::string& s);
inline bool is_final(JobState s) {
  return s == JobState::succeeded || s == JobState::failed || s == JobState::canceled;
}

struct JobRecord {
  std::string id;
  JobState state = JobState::queued;
  int priority = 50;
  std::int64_t seq = 0;                             // submission order: FIFO within a priority
  std::string created_at, started_at, finished_at;  // ISO 8601 UTC, empty when not yet
  // The typed spec and plan, made once at submission and carried: the worker, downloads and
  // renders read these, never the spec's JSON again (load_typed_job reads a stored record).
  BakeSpec spec;
  std::string device_constraint = "any";  // spec.device: any | cpu | gpu | a device id
  nlohmann::json input;  // filename, bytes, sha256, width, height, channel (the one read)
  // What makes the job doubtful although it was accepted, as sentences (an input smaller than
  // 4 x 4 or constant, a device kind no live worker has now); set at submission.
  nlohmann::json warnings = nlohmann::json::array();
  std::string notify;  // the URL told when the job ends (service/notifier.hpp); "": none
  double progress = 0.0;
  std::string stage;
  double eta_seconds = -1.0;  // < 0: unknown
  std::string device;         // the device that ran (or runs) it
  std::string owner;  // the worker holding the claim ("host/pid/device"); last holder once final
  int attempts = 0;   // claims so far; the running claim's attempt number
  nlohmann::json stages = nlohmann::json::array();
  nlohmann::json outputs = nlohmann::json::array();
  nlohmann::json error;         // null, or {code, message, field}
  std::string idempotency_key;  // unique within the tenant
  std::string request_hash;
  std::string tenant;  // the submitter's (auth.hpp); "" with --auth none
  Plan plan;           // plan_job at submission (planner.hpp); explain_plan shows it
  // The stored spec as it was when it no longer parses (a record from a daemon whose spec this
  // one refuses); null otherwise. `spec` is then the default and the job cannot run: use
  // readable_spec. Kept so that writing the record back loses nothing.
  nlohmann::json unreadable_spec;
  std::string spec_error;     // why it does not parse
  std::int64_t revision = 0;  // raised by every change the store makes to the record
};

// The record's spec as stored and shown: its normalised JSON, or the unreadable one as it was.
nlohmann::json spec_json(const JobRecord& job);
// The spec a job bakes, converts and renders with. Error(invalid_spec) for a record whose stored
// spec no longer parses, with why.
const BakeSpec& readable_spec(const JobRecord& job);
// Fills job.spec and job.plan from their stored JSON: the only place a stored record's spec is
// parsed. A plan stored before typed plans (SQLite schema 5, PostgreSQL 1, an old job.json), or
// one damaged, is plan_bake(spec): planned without the map's facts, refined once a worker reads
// the heights.
void load_typed_job(JobRecord& job, const nlohmann::json& spec, const nlohmann::json& plan);

// A record's identity and version, as JobStore::revision gives it.
struct JobRevision {
  std::int64_t seq = 0, rev = 0;
  std::string tenant;
};

// The job's ETag: a quoted "seq.rev", changing whenever the record does.
std::string job_etag(std::int64_t seq, std::int64_t rev);

// Current UTC time as "2026-12-13T23:10:00.123Z"; utc_time: any time point, the same way.
std::string utc_now();
std::string utc_time(std::chrono::system_clock::time_point t);

// What Idempotency-Key compares: the normalised spec and the input's SHA-256.
std::string request_hash(const nlohmann::json& normalised_spec, const std::string& input_sha256);
// Whether a stored request hash is this request's (an Idempotency-Key replay): its own hash, or
// for a spec left at format.compression "auto" the hash a daemon from before that default gave
// the same request ("zip").
bool same_request(const std::string& stored_hash, const nlohmann::json& normalised_spec,
                  const std::string& input_digest);
// What request_hash takes for a job's input record: its sha256, and the albedo image's after it
// when the job has one (input.albedo.sha256).
std::string inputs_digest(const nlohmann::json& input);

}  // namespace hbake::store
