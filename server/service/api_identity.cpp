#include "service/api_identity.hpp"

#include <cctype>
#include <string_view>
#include <utility>

namespace hbake::service {

namespace {

// RFC 6750 2.1: b64token = 1*( ALPHA / DIGIT / "-" / "." / "_" / "~" / "+" / "/" ) *"=".
// Anything past the token refuses it, whatever the store would say.
bool is_b64token(std::string_view t) {
  std::size_t i = 0;
  while (i < t.size() && (std::isalnum(static_cast<unsigned char>(t[i])) ||
                          std::string_view("-._~+/").find(t[i]) != std::string_view::npos))
    ++i;
  if (i == 0) return false;
  while (i < t.size() && t[i] == '=') ++i;
  return i == t.size();
}

}  // namespace

Principal caller(ApiContext& ctx, const httplib::Request& req) {
  if (!ctx.tokens) return {};
  // The whole value: the library decodes %XX in header values, and get_header_value returns
  // them as C strings, so "Bearer <token>%00junk" read through it was the bare token (200).
  const auto field = req.headers.find("Authorization");
  const std::string header = field == req.headers.end() ? "" : field->second;
  constexpr std::string_view kBearer = "bearer ";
  if (header.size() > kBearer.size()) {
    std::string scheme = header.substr(0, kBearer.size());
    for (char& ch : scheme) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    const std::string token = header.substr(kBearer.size());
    if (scheme == kBearer && is_b64token(token))
      if (auto p = ctx.tokens->authenticate(token)) return *p;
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
