// Fetching a finished job's outputs into a folder, each file written atomically.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "api_client.hpp"

namespace hbake::client {

struct FetchOptions {
  std::filesystem::path out_dir = ".";
  std::string format;  // empty: as baked (the job's "file"); else exr | png16 | tiff16
};

// Writes every output of `job` (a succeeded job's JSON) to out_dir/<file>, then out_dir/job.json,
// and returns the paths written. Each file goes to a hidden temp name first and is renamed over
// the target only when complete (and, for files fetched as baked, when its size and SHA-256
// match the job's), so a reader never sees half a map. Throws ClientError; a failed file leaves
// the previous one, if any, untouched.
std::vector<std::filesystem::path> fetch_outputs(ApiClient& api, const json& job,
                                                 const FetchOptions& options);

// Writes `bytes` to `path` through a temp file and rename (ClientError(local) on failure).
void write_file_atomically(const std::filesystem::path& path, const std::string& bytes);

// Lowercase hex SHA-256 of a file's contents.
std::string sha256_file(const std::filesystem::path& path);
std::string sha256_bytes(const std::string& bytes);

}  // namespace hbake::client
