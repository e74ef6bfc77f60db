// The job as the API shows it (docs/api.md, the Job object), from the store's record.
#pragma once

#include <nlohmann/json.hpp>

#include "service/store_names.hpp"

namespace hbake::service {

// Output URLs are relative to the server root.
nlohmann::json to_api_json(JobRecord job);

}  // namespace hbake::service
