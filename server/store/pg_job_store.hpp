// The job store in a PostgreSQL database (libpq), so the daemons of a farm can share one queue:
// `hbaked serve --store postgresql://USER@HOST:PORT/DB`. Coordination is PostgreSQL's own: a
// claim takes the first queued row with FOR UPDATE SKIP LOCKED, so two daemons never claim the
// same job and neither waits for the other's transaction; every fenced update names the attempt
// it acts for, exactly as in the SQLite store (job_store.hpp).
//
// The schema is versioned in the table hbake_schema and migrated on open under an advisory lock
// (two daemons starting at once migrate once); a database written by a newer hbaked is refused
// (Error(io), naming both versions). One connection, serialised by a mutex; a connection that
// breaks fails the call it broke (Error(io)) and is re-established on the next call, never
// re-running a statement that may have committed.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "store/job_store.hpp"
#include "store/pg_conn.hpp"
#include "store/pg_schema.hpp"
#include "store/store_rows.hpp"

namespace hbake::store {

class PgJobStore final : public JobStore {
 public:
  // The schema version this build writes (hbake_schema.version).
  static constexpr int kSchemaVersion = kPgSchemaVersion;

  explicit PgJobStore(const std::string& url);
  ~PgJobStore() override;
  PgJobStore(const PgJobStore&) = delete;
  PgJobStore& operator=(const PgJobStore&) = delete;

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
  bool shared() const override { return true; }
  // LISTEN hbake_jobs on a connection of its own (a trigger NOTIFYs every insert and update of a
  // job with its id); reconnects after a failure. A pooler in transaction mode does not pass
  // notifications on: the daemon's polling (streams read the store each second, workers poll the
  // queue) then still serves, only slower.
  void watch(std::function<void(const std::string& id)> on_change) override;
  void unwatch() override;

  // How long a failed store call keeps health() reporting it.
  static constexpr std::chrono::seconds kErrorMemory{10};

 private:
  // Runs `f` under the mutex on a live connection; an Error it throws is remembered for health()
  // and rethrown.
  template <class F>
  auto locked(F f);
  std::string url_;
  std::mutex mutex_;
  PgConn conn_;  // under mutex_
  std::atomic<bool> stop_watch_{false};
  std::thread watcher_;       // watch()
  rows::ErrorMemory errors_;  // under mutex_
};

}  // namespace hbake::store
