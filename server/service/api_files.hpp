// A succeeded job's files as the API serves them (api_files.cpp): what other handlers that read
// a job's outputs share.
#pragma once

#include <string>
#include <utility>

#include "service/store_names.hpp"

namespace hbake::service {

// 409 unless the job succeeded: `what` ("outputs", "previews", "renders") exist once it did.
void require_succeeded(const JobRecord& job, const char* what);

// The file and SHA-256 a job lists for `map` (empty when it has no such map).
std::pair<std::string, std::string> listed_map(const JobRecord& job, const std::string& map);

}  // namespace hbake::service
