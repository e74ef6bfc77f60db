// Who is asking the v1 API, what they may do (scopes) and what they may see (their tenant's jobs).
#pragma once

#include <httplib.h>

#include <optional>
#include <string>

#include "service/api_context.hpp"
#include "service/api_errors.hpp"
#include "service/auth.hpp"
#include "service/store_names.hpp"

namespace hbake::service {

// The caller of `req`: with --auth none the anonymous admin; otherwise its bearer token's
// principal (the pre-routing check has refused requests without a valid one).
Principal caller(ApiContext& ctx, const httplib::Request& req);

// The 403 for a caller whose token lacks the scope a route needs; nullopt when it has it.
std::optional<ApiError> missing_scope(const Principal& who, Scope needed);

// Another tenant's job does not exist for the caller.
JobRecord must_get(ApiContext& ctx, const std::string& id, const Principal& who);

}  // namespace hbake::service
