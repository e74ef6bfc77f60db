// `hbake submit DIR/ | GLOB | FILE... --out DIR --jobs N`: many height maps with one spec, each
// into DIR/<name>/, N in flight, resumable. Each item's Idempotency-Key is derived from the
// file's SHA-256 and the normalised spec (batch_key), so running the same batch again after an
// interruption gets back the jobs the server already has instead of baking them twice; an item
// whose folder holds its maps with the SHA-256s recorded in hbake-batch.json is not even asked
// for. The Python client's submit_many (client/python) keeps the same record and key.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "api_client.hpp"
#include "job_watch.hpp"

namespace hbake::client {

// The files named by `inputs`: a folder's image files (by extension, sorted), a pattern's
// matches (glob(3), for patterns the shell left alone) and plain files, in that order, each once.
// Throws ClientError(usage) for an input that names nothing.
std::vector<std::filesystem::path> expand_batch_inputs(const std::vector<std::string>& inputs);

// Each file's folder name under --out: its stem; repeats get -2, -3, ...
std::vector<std::string> batch_names(const std::vector<std::filesystem::path>& files);

// "hbake-batch-" + SHA-256 of (the height file's SHA-256 in hex, "\n", the spec as compact JSON
// with sorted keys).
std::string batch_key(const std::string& height_bytes, const json& spec);

// The record a finished item leaves in its folder.
inline constexpr const char* kBatchRecord = "hbake-batch.json";

// How an item's maps were obtained in this run.
inline constexpr const char* kBaked = "baked";            // a new job, baked for this run
inline constexpr const char* kReattached = "reattached";  // the server's job for the item's key
inline constexpr const char* kSkipped = "skipped";        // its folder held them: nothing asked

struct BatchItem {
  std::filesystem::path file;
  std::string name;
  // pending (not started), queued, running, succeeded, failed, canceled, error (the client's)
  std::string state = "pending";
  std::string obtained;  // kBaked, kReattached, kSkipped; empty while it has no job
  std::string job_id;
  JobView progress;
  // The job's time on its worker (finished_at - started_at, as the server reports them); absent
  // for a skipped item and a job that never started.
  std::optional<double> bake_seconds;
  double seconds = 0.0;  // the wall-clock time this run spent on the item
  std::string error;
  bool ended = false;  // the item's last report: its state is the one it ends this run with
};

struct BatchOptions {
  std::filesystem::path out_dir;
  int jobs = 4;
  WaitOptions wait;  // wait.stop, once set, interrupts the batch (below)
  // On an interrupt: leave the items' jobs queued or running on the server (else cancel them).
  bool keep_running = false;
  std::string notify;  // each item's job tells this URL when it ends; empty: none
};

// The seconds between two of the server's UTC timestamps ("2026-12-13T23:10:00.123Z"), b - a;
// nullopt when either is not one.
std::optional<double> seconds_between(const std::string& a, const std::string& b);

// Runs the batch: items in input order, each submitted, followed and fetched by one of
// options.jobs workers (one connection each). on_update(item) is called, serialised, on every
// change. One item's failure is recorded in it; the others go on. Once options.wait.stop is set
// no item starts, and each item in flight has its job canceled (unless options.keep_running; a
// running job is waited for a few seconds to stop) and ends with the job's state then; a job that
// finished meanwhile is fetched as usual.
std::vector<BatchItem> run_batch(const ClientOptions& client,
                                 const std::vector<std::filesystem::path>& files, const json& spec,
                                 const BatchOptions& options,
                                 const std::function<void(const BatchItem&)>& on_update);

}  // namespace hbake::client
