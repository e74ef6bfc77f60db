// `hbake submit DIR/ | GLOB | FILE... --out DIR --jobs N`: many height maps with one spec, each
// into DIR/<name>/, N in flight, resumable. Each item's Idempotency-Key is derived from the
// file's SHA-256 and the normalised spec (batch_key), so running the same batch again after an
// interruption gets back the jobs the server already has instead of baking them twice; an item
// whose folder holds its maps with the SHA-256s recorded in hbake-batch.json is not even asked
// for. The Python client's submit_many (client/python) keeps the same record and key.
#pragma once

#include <filesystem>
#include <functional>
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

struct BatchItem {
  std::filesystem::path file;
  std::string name;
  std::string state = "pending";  // pending, queued, running, succeeded, failed, canceled, error
  std::string job_id;
  JobView progress;
  double seconds = 0.0;
  std::string error;
  bool cached = false;  // found complete in its folder: nothing asked of the server
};

struct BatchOptions {
  std::filesystem::path out_dir;
  int jobs = 4;
  WaitOptions wait;
};

// Runs the batch: items in input order, each submitted, followed and fetched by one of
// options.jobs workers (one connection each). on_update(item) is called, serialised, on every
// change. One item's failure is recorded in it; the others go on.
std::vector<BatchItem> run_batch(const ClientOptions& client,
                                 const std::vector<std::filesystem::path>& files, const json& spec,
                                 const BatchOptions& options,
                                 const std::function<void(const BatchItem&)>& on_update);

}  // namespace hbake::client
