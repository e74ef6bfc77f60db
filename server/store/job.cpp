#include "store/job.hpp"

#include <chrono>
#include <cstdio>
#include <ctime>

#include "bake/plan_json.hpp"
#include "bake/planner.hpp"
#include "common/error.hpp"
#include "common/sha256.hpp"

namespace hbake::store {

const char* state_name(JobState s) {
  switch (s) {
    case JobState::queued:
      return "queued";
    case JobState::running:
      return "running";
    case JobState::succeeded:
      return "succeeded";
    case JobState::failed:
      return "failed";
    case JobState::canceled:
      return "canceled";
  }
  return "?";
}

std::optional<JobState> parse_state(const std::string& s) {
  for (JobState st : {JobState::queued, JobState::running, JobState::succeeded, JobState::failed,
                      JobState::canceled})
    if (s == state_name(st)) return st;
  return std::nullopt;
}

nlohmann::json spec_json(const JobRecord& job) {
  return job.unreadable_spec.is_null() ? job.spec.to_json() : job.unreadable_spec;
}

const BakeSpec& readable_spec(const JobRecord& job) {
  if (!job.spec_error.empty())
    throw Error(ErrorCode::invalid_spec,
                "the stored spec of job " + job.id + " no longer parses: " + job.spec_error,
                "spec");
  return job.spec;
}

void load_typed_job(JobRecord& job, const nlohmann::json& spec, const nlohmann::json& plan) {
  try {
    job.spec = parse_spec(spec);
  } catch (const std::exception& e) {
    job.spec = BakeSpec();
    job.unreadable_spec = spec;
    job.spec_error = e.what();
    return;
  }
  std::optional<Plan> stored;
  try {
    stored = plan_from_json(plan);
  } catch (const Error&) {
    // A damaged stored plan: the spec's own plan without the map's facts is always a right one
    // (the worker refines it by the heights).
  }
  job.plan = stored ? std::move(*stored) : plan_bake(job.spec);
}

std::string job_etag(std::int64_t seq, std::int64_t rev) {
  return "\"" + std::to_string(seq) + "." + std::to_string(rev) + "\"";
}

std::string utc_now() {
  return utc_time(std::chrono::system_clock::now());
}

std::string request_hash(const nlohmann::json& normalised_spec, const std::string& input_sha256) {
  return sha256_hex(normalised_spec.dump() + "\n" + input_sha256);
}

bool same_request(const std::string& stored_hash, const nlohmann::json& normalised_spec,
                  const std::string& input_digest) {
  if (stored_hash == request_hash(normalised_spec, input_digest)) return true;
  // Stored before format.compression "auto" became the default: the same request normalised
  // with "zip" then (both lossless: the same maps).
  const nlohmann::json* format =
      normalised_spec.contains("format") ? &normalised_spec["format"] : nullptr;
  if (!format || format->value("compression", std::string()) != "auto") return false;
  nlohmann::json legacy = normalised_spec;
  legacy["format"]["compression"] = "zip";
  return stored_hash == request_hash(legacy, input_digest);
}

std::string inputs_digest(const nlohmann::json& input) {
  std::string d = input.value("sha256", std::string());
  if (input.contains("albedo") && input["albedo"].is_object())
    d += "\nalbedo " + input["albedo"].value("sha256", std::string());
  return d;
}

std::string utc_time(std::chrono::system_clock::time_point now) {
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms));
  return buf;
}

}  // namespace hbake::store
