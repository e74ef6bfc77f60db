#include "service/api_query.hpp"

#include "service/api_errors.hpp"

namespace hbake::service {

std::optional<std::string> query_param(const httplib::Request& req, const char* name) {
  const std::size_t n = req.get_param_value_count(name);
  if (n == 0) return std::nullopt;
  if (n > 1)
    throw ApiError{422, "invalid_argument", std::string(name) + " is given more than once", name};
  return req.get_param_value(name);
}

bool query_flag(const httplib::Request& req, const char* name, bool fallback) {
  const auto v = query_param(req, name);
  if (!v) return fallback;
  if (*v == "true") return true;
  if (*v == "false") return false;
  throw ApiError{422, "invalid_argument",
                 std::string(name) + " must be true or false, not '" + *v + "'", name};
}

}  // namespace hbake::service
