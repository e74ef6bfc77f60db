// Durable job records behind one interface, so the queue can live in an embedded SQLite file
// (one daemon: sqlite_job_store.hpp) or in a database several daemons share.
//
// Claims are fenced by an attempt number. claim_next() increments the job's `attempts` and
// records the claimant as `owner`; update_progress, finish and requeue name the attempt they act
// for and return false, changing nothing, when the job is no longer running under that attempt
// (it was re-queued by a drain or a restart, and perhaps claimed again). A worker that is refused
// has lost the job: it drops it and records nothing.
//
// Error contract: Error(io) when the store itself fails, naming the backend call and message;
// Error(insufficient_storage) when it fails for lack of disk space; Error(internal) when finish()
// is asked for a state that is not final.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "store/job.hpp"

namespace hbake::store {

// What a progress write answers: whether the attempt still holds the job (false: refused,
// nothing changed, the caller no longer holds it), and whether a cancel asked for it since
// (request_cancel: a DELETE that reached another daemon).
struct ProgressAck {
  bool held = false;
  bool cancel_requested = false;
  explicit operator bool() const { return held; }
};

// A worker as the store last heard of it.
struct WorkerRecord {
  std::string id;            // "host/pid"
  nlohmann::json info;       // as heartbeat() gave it
  std::string started_at;    // first heartbeat, ISO 8601 UTC
  double heartbeat_age = 0;  // seconds since the last heartbeat
};

// A job requeue_lost() took from a worker that went silent.
struct LostJob {
  std::string id;
  int attempt = 0;                    // the attempt that was lost
  std::string worker;                 // who held it
  JobState state = JobState::queued;  // queued again, or failed (attempts used up)
};

// The worker a claim's owner ("host/pid/device") belongs to: the owner up to its last '/', or
// the whole owner when it has none.
std::string worker_of(const std::string& owner);
// A device's name across a farm, "host/device", from a claim's owner ("host/pid/device") and the
// device's id: what a spec's `device` may name to pick one machine's device.
std::string qualified_device(const std::string& owner, const std::string& device_id);
// The error of a job that lost its worker `max_attempts` times: every lost attempt ({attempt,
// worker, at}), listed.
nlohmann::json worker_lost_error(const nlohmann::json& lost_attempts, int max_attempts);
// `lost` (a job's list of lost attempts) with this one appended.
nlohmann::json with_lost_attempt(nlohmann::json lost, int attempt, const std::string& worker);

class JobStore {
 public:
  virtual ~JobStore() = default;

  // Inserts a queued job (assigns seq). If `job.idempotency_key` is set and a job of the same
  // tenant with that key exists, inserts nothing and returns the existing record instead.
  virtual JobRecord insert_or_get(JobRecord job) = 0;

  virtual std::optional<JobRecord> get(const std::string& id) = 0;
  // Which version of the record the store holds (cheaper than get): the API's ETag, and the key
  // of its cache of job bodies. Every change to a record raises `rev`; `seq` tells a record
  // restored under an old id from the one that had it before.
  virtual std::optional<JobRevision> revision(const std::string& id) = 0;
  virtual std::optional<JobRecord> find_by_idempotency_key(const std::string& key,
                                                           const std::string& tenant) = 0;

  // Newest first. `before_seq` (0: from the newest) pages backwards; `tenant`: only its jobs
  // (nullopt: every tenant's).
  virtual std::vector<JobRecord> list(std::optional<JobState> state, int limit,
                                      std::int64_t before_seq,
                                      const std::optional<std::string>& tenant) = 0;

  // The next queued job this device may run (its constraint "any", the device's id, its kind, or
  // its farm-wide name qualified_device(owner, device_id)); highest priority, then oldest; marked
  // running on `device_id` for `owner` (a worker identity, "host/pid/device") atomically, so two
  // workers never claim the same job. The record's `attempts` is this claim's attempt number.
  virtual std::optional<JobRecord> claim_next(const std::string& owner,
                                              const std::string& device_id,
                                              const std::string& device_kind) = 0;

  // The calls below act only while the job runs under `attempt`; false: refused, nothing
  // changed, the caller no longer holds the job.
  [[nodiscard]] virtual ProgressAck update_progress(const std::string& id, int attempt,
                                                    double fraction, const std::string& stage,
                                                    double eta_seconds) = 0;
  // Final state with its stages, outputs and error; succeeded also sets progress 1, stage "done".
  // Only a succeeded job keeps `outputs`: any other final state records none.
  [[nodiscard]] virtual bool finish(const std::string& id, int attempt, JobState state,
                                    const nlohmann::json& stages, const nlohmann::json& outputs,
                                    const nlohmann::json& error) = 0;
  // Asks the worker running job `id` (on whichever daemon) to stop: true when the job is running
  // and now carries the request, which its worker sees at its next progress write (at most a
  // second apart) and ends the job canceled. A new claim clears it.
  [[nodiscard]] virtual bool request_cancel(const std::string& id) = 0;
  // Back to queued (a drain past its grace period).
  [[nodiscard]] virtual bool requeue(const std::string& id, int attempt) = 0;

  // Leases. A worker (one daemon: "host/pid") heartbeats every few seconds; a claim it holds
  // (owner "WORKER/DEVICE", see worker_of) stays its own while that heartbeat is fresh. `info`:
  // what /v1/devices shows of it (its devices and their jobs).
  virtual void heartbeat(const std::string& worker, const nlohmann::json& info) = 0;
  // Removes the worker's row (a clean shutdown): jobs it still runs are lost at once.
  virtual void retire_worker(const std::string& worker) = 0;
  // The workers whose heartbeat is younger than `fresh`, oldest registration first.
  virtual std::vector<WorkerRecord> workers(std::chrono::milliseconds fresh) = 0;
  // Removes the rows of workers silent for longer than `silent_for` (daemons that died without
  // retiring: one row per start would pile up); returns how many. Their jobs are unaffected:
  // requeue_lost takes a job whose worker has no fresh row, and a removed row is not fresh. A
  // worker that heartbeats again registers anew.
  virtual int forget_workers(std::chrono::milliseconds silent_for) = 0;
  // Every running job whose worker has no heartbeat younger than `lease` goes back to the queue,
  // or, once this is the `max_attempts`-th attempt it lost so, to failed (error "worker_lost"
  // listing each lost attempt; attempts ended by a drain do not count). Each change is fenced by
  // the attempt it ends, so daemons reaping at the same time change a job once. Lease 0: every
  // running job (the startup of the only daemon on a store).
  virtual std::vector<LostJob> requeue_lost(std::chrono::milliseconds lease, int max_attempts) = 0;
  // queued -> canceled at once; returns the record after the change (or unchanged if it was not
  // queued), nullopt for an unknown id.
  virtual std::optional<JobRecord> cancel_queued(const std::string& id) = 0;

  virtual std::map<JobState, std::int64_t> counts() = 0;
  virtual std::int64_t count(JobState state, const std::optional<std::string>& tenant) = 0;

  // Inserts a record as given (state, times, outputs; seq assigned in call order): how
  // `hbaked store recover` rebuilds the store from the job folders.
  virtual void restore(const JobRecord& job) = 0;
  // Deletes a finished job's record; false, changing nothing, when the id is unknown or the job
  // is queued or running.
  [[nodiscard]] virtual bool remove(const std::string& id) = 0;
  // Ids of finished jobs whose finished_at (ISO 8601 UTC, as utc_now) is before `cutoff`,
  // oldest first, at most `limit`.
  virtual std::vector<std::string> list_finished_before(const std::string& cutoff, int limit) = 0;
  // Calls `on_change(id)` (on a thread of the store's) whenever another process changes a job:
  // how a daemon of a farm hears at once of the work of the others (PostgreSQL: LISTEN/NOTIFY).
  // A store only one daemon uses has nothing to report and never calls it. At most one watcher;
  // it stops with the store.
  virtual void watch(std::function<void(const std::string& id)> on_change) { (void)on_change; }
  // Stops the watcher (joined: on_change is not running and will not run again).
  virtual void unwatch() {}
  // Empty while the store answers; otherwise why not (a failing probe, or a store error in the
  // last few seconds). /readyz reports it.
  virtual std::string health() = 0;
  // Whether other daemons may share this store (a farm's database): jobs may then run, and
  // devices exist, elsewhere.
  virtual bool shared() const = 0;
};

}  // namespace hbake::store
