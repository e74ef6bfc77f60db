// The daemon's data directory, and the guards around it:
//
//   DATA/hbaked.lock         exclusive flock of the daemon (or `hbaked store recover`), its pid
//   DATA/jobs.sqlite         the job store (open_job_store)
//   DATA/jobs/<id>/job.json  the record as submitted: enough to rebuild it without the store
//   DATA/jobs/<id>/input     the uploaded height image
//   DATA/jobs/<id>/out/      the maps and manifest.json (bake/pipeline.hpp, run_pipeline)
//   DATA/jobs/<id>/attempt-<n>/  where attempt n bakes, moved to out/ once it is the job's end
//
// Folders are created and removed durably (the parent folder is synced), like the files in them.
#pragma once

#include <chrono>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "bake/pipeline.hpp"
#include "service/store_names.hpp"

namespace hbake::service {

// An exclusive flock on DATA/hbaked.lock, with this process's pid written in it, held for the
// object's life. Throws Error(io) naming the lock file and the holder's pid when another process
// holds it (a second daemon on the same data dir).
class DataDirLock {
 public:
  explicit DataDirLock(const std::filesystem::path& data_dir);
  ~DataDirLock();
  DataDirLock(const DataDirLock&) = delete;
  DataDirLock& operator=(const DataDirLock&) = delete;

 private:
  int fd_ = -1;
};

std::filesystem::path job_dir(const std::filesystem::path& data_dir, const std::string& id);
// Where attempt `attempt` of a job writes its maps (DATA/jobs/<id>/attempt-<n>).
std::filesystem::path attempt_out_dir(const std::filesystem::path& data_dir, const std::string& id,
                                      int attempt);
// Where a succeeded job's file `file` is: DATA/jobs/<id>/out/<file>, or, in the moment between
// the store accepting attempt `attempt`'s finish and publish_attempt_outputs moving its folder,
// that folder's. (The move is one rename: one of the two always holds the file.)
std::filesystem::path output_path(const std::filesystem::path& data_dir, const std::string& id,
                                  int attempt, const std::string& file);
// Removes the folders of a job's attempts before `attempt` (a crash, a lost lease or a shutdown
// left them): the attempt that supersedes them calls it when it starts.
void remove_superseded_attempts(const std::filesystem::path& data_dir, const std::string& id,
                                int attempt);
// Makes an attempt's maps the job's: its folder becomes DATA/jobs/<id>/out (replacing any out/
// a crashed publish left), durably. Call only after the store accepted the attempt's finish.
void publish_attempt_outputs(const std::filesystem::path& data_dir, const std::string& id,
                             int attempt);

// The bake of a job's attempt `attempt`: its stored input (and albedo), its spec, its out folder
// (attempt_out_dir). The scheduler runs it; the API reads the job's height field through it.
PipelineRequest job_pipeline_request(const std::filesystem::path& data_dir, const JobRecord& job,
                                     std::int64_t max_pixels, int attempt);

// DATA/jobs/<id>/ with job.json, input and (when the job has one) albedo, each written
// atomically, the folder durably. On any error nothing of the folder remains, and the error is
// rethrown (Error(insufficient_storage) on a full disk).
void write_job_folder(const std::filesystem::path& data_dir, const JobRecord& job,
                      std::span<const std::byte> input,
                      std::optional<std::span<const std::byte>> albedo = std::nullopt);
// Removes DATA/jobs/<id>/ and syncs DATA/jobs (no error when it is already gone).
void remove_job_folder(const std::filesystem::path& data_dir, const std::string& id);
// The same after a failed submission, while another error is on its way: never throws, logs
// what it could not remove.
void discard_job_folder(const std::filesystem::path& data_dir, const std::string& id) noexcept;

// Refuses to go on (Error(io), naming `hbaked store recover --data-dir DIR`) when jobs.sqlite is
// missing or empty while job folders exist: opening it would start an empty queue and silently
// lose every job in them.
void check_store_present(const std::filesystem::path& data_dir);

struct RecoveryReport {
  int succeeded = 0;  // a valid manifest whose every output file matches its size and SHA-256
  int queued = 0;     // everything else with a job.json and an input: baked again
  std::vector<std::string> skipped;  // "<id>: why"
  std::string moved_aside;           // where a damaged or empty database went, if any
};

// `hbaked store recover`: rebuilds DATA/jobs.sqlite from the job folders under the data-dir
// lock. Refuses (Error(io)) when jobs.sqlite is healthy and holds jobs; a damaged or empty one
// (with its -wal and -shm) is moved aside to jobs.sqlite.damaged-<time>. The new database is
// built under another name and renamed into place, so a crash midway leaves nothing half-built.
RecoveryReport recover_store(const std::filesystem::path& data_dir);

// A finished job's record, then its folder (DELETE ?purge=true and the retention sweep). False,
// removing nothing, when the job is unknown or still queued or running.
bool purge_finished_job(JobStore& store, const std::filesystem::path& data_dir,
                        const std::string& id);

// `--retain-hours`: a thread that purges finished jobs older than `retain` (by finished_at),
// checking every retain/10 (between 1 s and 5 min). Stops with the object.
class RetentionSweeper {
 public:
  RetentionSweeper(JobStore& store, std::filesystem::path data_dir,
                   std::chrono::milliseconds retain);
  ~RetentionSweeper();
  RetentionSweeper(const RetentionSweeper&) = delete;
  RetentionSweeper& operator=(const RetentionSweeper&) = delete;

  // One pass: purges what is past retention now; returns how many jobs it removed.
  int sweep();

 private:
  JobStore& store_;
  std::filesystem::path data_dir_;
  std::chrono::milliseconds retain_;
  std::jthread thread_;
};

}  // namespace hbake::service
