#include "service/api_identity.hpp"

#include <cctype>
#include <string_view>
#include <utility>

namespace hbake::service {

Principal caller(ApiContext& ctx, const httplib::Request& req) {
  if (!ctx.tokens) return {};
  const std::string header = req.get_header_value("Authorization");
  constexpr std::string_view kBearer = "bearer ";
  if (header.size() > kBearer.size()) {
    std::string scheme = header.substr(0, kBearer.size());
    for (char& ch : scheme) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    if (scheme == kBearer)
      if (auto p = ctx.tokens->authenticate(header.substr(kBearer.size()))) return *p;
  }
  throw ApiError{401, "unauthorized",
                 "this route needs Authorization: Bearer <token> (hbaked token create)", ""};
}

std::optional<ApiError> missing_scope(const Principal& who, Scope needed) {
  if (who.allows(needed)) return std::nullopt;
  return ApiError{403, "forbidden",
                  std::string("this route needs a token with scope '") + scope_name(needed) +
                      "'; this one has '" + scope_name(who.scope) + "'",
                  ""};
}

JobRecord must_get(ApiContext& ctx, const std::string& id, const Principal& who) {
  auto job = ctx.store.get(id);
  if (!job || !who.sees(job->tenant)) throw ApiError{404, "not_found", "no job '" + id + "'", ""};
  return std::move(*job);
}

}  // namespace hbake::service
