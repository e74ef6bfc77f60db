// How the v1 API answers and fails: JSON bodies, the {"error": {...}} answer, the mapping of
// hbake::Error codes to HTTP statuses (docs/api.md), and the wrapper that turns whatever a handler
// throws into exactly one such answer.
#pragma once

#include <httplib.h>

#include <exception>
#include <nlohmann/json.hpp>
#include <string>

#include "common/error.hpp"
#include "service/api_context.hpp"

namespace hbake::service {

// An error answer: the status, a stable code, a message, and the field when one is at fault.
struct ApiError {
  int status;
  std::string code;
  std::string message;
  std::string field;
  int retry_after = 0;  // seconds, 0: no Retry-After header
};

// Bytes from the request (a path, a filename) may be invalid UTF-8: replaced, never thrown
// (a throw here escaped every handler and ended the process).
std::string dump_json(const nlohmann::json& body);

void send_json(httplib::Response& res, int status, const nlohmann::json& body);

void send_error(httplib::Response& res, const ApiError& e);

// hbake::Error from the engine, spec parser or image decoder -> HTTP (docs/api.md).
ApiError from_error(const Error& e);

// Runs a handler; whatever it throws becomes one JSON error answer.
template <class F>
auto guarded(ApiContext& ctx, F f) {
  return [&ctx, f](const httplib::Request& req, httplib::Response& res) {
    try {
      // A worker serves its health and metrics only: jobs go through the farm's API daemons.
      if (ctx.options.role == Role::worker && req.path.rfind("/v1/", 0) == 0)
        throw ApiError{404, "not_found",
                       "this daemon is a worker (--role worker): it serves /livez, /readyz and "
                       "/metrics; send API requests to an API daemon of the farm",
                       ""};
      f(req, res);
    } catch (const ApiError& e) {
      send_error(res, e);
    } catch (const Error& e) {
      send_error(res, from_error(e));
    } catch (const std::exception& e) {
      send_error(res, {500, "internal", e.what(), ""});
    }
    ctx.metrics.count_request(res.status);
  };
}

}  // namespace hbake::service
