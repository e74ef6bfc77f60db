// The job store in one SQLite file, WAL mode with synchronous=FULL, so a job whose insert
// returned survives a kill -9 or a power cut. One connection, serialised by a mutex: the daemon's
// write rate (a few rows per job, progress at a coarse interval) is far below what that allows.
//
// The schema is versioned with PRAGMA user_version and migrated on open, so a database written by
// an older hbaked opens with its jobs; one written by a newer hbaked is refused (Error(io)).
// Opening runs PRAGMA quick_check: a damaged file is refused (Error(io), naming what the check
// found) rather than served as a broken queue.
#pragma once

#include <chrono>
#include <mutex>
#include <string>

#include "store/job_store.hpp"
#include "store/sqlite_db.hpp"
#include "store/store_rows.hpp"

namespace hbake::store {

class SqliteJobStore final : public JobStore {
 public:
  // The schema version this build writes (PRAGMA user_version).
  static constexpr int kSchemaVersion = 8;

  explicit SqliteJobStore(const std::string& path);
  ~SqliteJobStore() override;
  SqliteJobStore(const SqliteJobStore&) = delete;
  SqliteJobStore& operator=(const SqliteJobStore&) = delete;

  JobRecord insert_or_get(JobRecord job) override;
  std::optional<JobRecord> get(const std::string& id) override;
  std::optional<JobRevision> revision(const std::string& id) override;
  std::optional<JobRecord> find_by_idempotency_key(const std::string& key,
                                                   const std::string& tenant) override;
  std::vector<JobRecord> list(std::optional<JobState> state, int limit, std::int64_t before_seq,
                              const std::optional<std::string>& tenant) override;
  std::optional<JobRecord> claim_next(const std::string& owner, const std::string& device_id,
                                      const std::string& device_kind) override;
  ProgressAck update_progress(const std::string& id, int attempt, double fraction,
                              const std::string& stage, double eta_seconds) override;
  bool request_cancel(const std::string& id) override;
  bool finish(const std::string& id, int attempt, JobState state, const nlohmann::json& stages,
              const nlohmann::json& outputs, const nlohmann::json& error) override;
  bool requeue(const std::string& id, int attempt) override;
  void heartbeat(const std::string& worker, const nlohmann::json& info) override;
  void retire_worker(const std::string& worker) override;
  int forget_workers(std::chrono::milliseconds silent_for) override;
  std::vector<WorkerRecord> workers(std::chrono::milliseconds fresh) override;
  std::vector<LostJob> requeue_lost(std::chrono::milliseconds lease, int max_attempts) override;
  std::optional<JobRecord> cancel_queued(const std::string& id) override;
  std::map<JobState, std::int64_t> counts() override;
  std::int64_t count(JobState state, const std::optional<std::string>& tenant) override;
  void restore(const JobRecord& job) override;
  bool remove(const std::string& id) override;
  std::vector<std::string> list_finished_before(const std::string& cutoff, int limit) override;
  std::string health() override;
  bool shared() const override { return false; }

  // How long a failed store call keeps health() reporting it.
  static constexpr std::chrono::seconds kErrorMemory{10};

 private:
  std::optional<JobRecord> get_locked(const std::string& id);
  // Runs `f` under the mutex; an Error it throws is remembered for health() and rethrown.
  template <class F>
  auto locked(F f);

  std::mutex mutex_;
  SqliteDb db_;               // under mutex_, with its reusable statements
  rows::ErrorMemory errors_;  // under mutex_
};

}  // namespace hbake::store
