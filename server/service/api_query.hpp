// Query parameters as the API reads them: each at most once, and a flag exactly `true` or
// `false`. A value the API does not take is refused (422 naming the parameter), never read as
// its default (`?purge=yes` used to cancel instead of purging).
#pragma once

#include <httplib.h>

#include <optional>
#include <string>

namespace hbake::service {

// The parameter's value, nullopt when absent; 422 when it is given more than once (with
// different values: the library merges repeats of the same `key=value`).
std::optional<std::string> query_param(const httplib::Request& req, const char* name);

// `true` or `false` (only those: not 1, yes, or an empty value); `fallback` when absent.
bool query_flag(const httplib::Request& req, const char* name, bool fallback);

}  // namespace hbake::service
