// Durable job records: SQLite in WAL mode with synchronous=FULL, so a job whose insert returned
// survives a kill -9 or a power cut. One connection, serialised by a mutex: the daemon's write
// rate (a few rows per job, progress at a coarse interval) is far below what that allows.
//
// Error contract: Error(io) naming the SQLite call and message.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "service/job.hpp"

struct sqlite3;

namespace hbake::service {

class JobStore {
 public:
  explicit JobStore(const std::string& path);
  ~JobStore();
  JobStore(const JobStore&) = delete;
  JobStore& operator=(const JobStore&) = delete;

  // Inserts a queued job (assigns seq). If `job.idempotency_key` is set and a job with that key
  // exists, inserts nothing and returns the existing record instead.
  JobRecord insert_or_get(JobRecord job);

  std::optional<JobRecord> get(const std::string& id);
  std::optional<JobRecord> find_by_idempotency_key(const std::string& key);

  // Newest first. `before_seq` (0: from the newest) pages backwards.
  std::vector<JobRecord> list(std::optional<JobState> state, int limit, std::int64_t before_seq);

  // The next queued job this device may run (highest priority, then oldest), marked running on
  // `device_id` in the same transaction, so two workers never claim the same job.
  std::optional<JobRecord> claim_next(const std::string& device_id, const std::string& device_kind);

  void update_progress(const std::string& id, double fraction, const std::string& stage,
                       double eta_seconds);
  // Final state with its stages, outputs and error.
  void finish(const std::string& id, JobState state, const nlohmann::json& stages,
              const nlohmann::json& outputs, const nlohmann::json& error);
  // Back to queued (drain, or a restart after a crash).
  void requeue(const std::string& id);
  // Every running job back to queued; returns how many.
  int requeue_running();
  // queued -> canceled at once; returns the record after the change (or unchanged if final).
  std::optional<JobRecord> cancel_queued(const std::string& id);

  std::map<JobState, std::int64_t> counts();
  std::int64_t count(JobState state);

 private:
  std::mutex mutex_;
  sqlite3* db_ = nullptr;
};

}  // namespace hbake::service
