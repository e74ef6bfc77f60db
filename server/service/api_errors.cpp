#include "service/api_errors.hpp"

namespace hbake::service {

using nlohmann::json;

std::string dump_json(const json& body) {
  return body.dump(-1, ' ', false, json::error_handler_t::replace);
}

void send_json(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(dump_json(body), "application/json");
}

void send_error(httplib::Response& res, const ApiError& e) {
  // The last stop before the caller: a message that quotes request bytes leaves as printable text.
  json err = {{"code", e.code}, {"message", printable(e.message)}};
  if (!e.field.empty()) err["field"] = e.field;
  if (e.retry_after > 0) res.set_header("Retry-After", std::to_string(e.retry_after));
  send_json(res, e.status, {{"error", err}});
}

ApiError from_error(const Error& e) {
  // An image error names its part: the albedo's say so, every other is the height's.
  const std::string image = e.field() == "albedo" ? "albedo" : "height";
  switch (e.code()) {
    case ErrorCode::invalid_spec:
      return {422, "invalid_spec", e.what(), e.field()};
    case ErrorCode::invalid_image:
      return {422, "invalid_image", e.what(), image};
    case ErrorCode::unsupported_image:
      return {415, "unsupported_image", e.what(), image};
    case ErrorCode::image_too_large:
      return {413, "too_large", e.what(), image};
    case ErrorCode::non_finite:
      return {422, "non_finite", e.what(), image};
    case ErrorCode::no_device:
      return {503, "no_device", e.what(), "device"};
    case ErrorCode::insufficient_storage:
      return {507, "insufficient_storage", e.what(), ""};
    case ErrorCode::invalid_option:  // a daemon's flag (serve_config.hpp): never a request's
    default:
      return {500, "internal", e.what(), ""};
  }
}

}  // namespace hbake::service
