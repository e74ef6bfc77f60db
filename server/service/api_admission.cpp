// Admission: what the API refuses from the request line and headers alone, before any body is
// read (the pre-routing handler, mount_api): the caller and its scope, the submission limits,
// the body's encoding and size, and the bytes of bodies being received at once.
#include <httplib.h>

#include <cstddef>
#include <cstdint>
#include <exception>
#include <optional>
#include <string>
#include <string_view>

#include "service/api_errors.hpp"
#include "service/api_handlers.hpp"
#include "service/api_identity.hpp"
#include "service/http_api.hpp"
#include "service/http_front.hpp"

namespace hbake::service {
namespace {

// POST /v1/jobs while draining, or over a queue limit or the tenant's submission rate.
std::optional<ApiError> submission_refusal(ApiContext& ctx, const Principal& who) {
  if (ctx.draining)
    return ApiError{503, "draining", "the daemon is shutting down; retry elsewhere or later", "",
                    5};
  // The queue limits, before the body is read (post_job checks them again, atomically
  // enough: a few over the limit at once is harmless).
  if (ctx.store.count(JobState::queued, std::nullopt) >= ctx.options.max_queue)
    return ApiError{429, "queue_full",
                    "the queue holds " + std::to_string(ctx.options.max_queue) + " jobs", "", 5};
  if (ctx.limiter.max_queued() > 0 &&
      ctx.store.count(JobState::queued, who.tenant) >= ctx.limiter.max_queued())
    return ApiError{429, "tenant_queue_full",
                    "tenant '" + who.tenant + "' has " + std::to_string(ctx.limiter.max_queued()) +
                        " jobs queued, its limit",
                    "", 10};
  if (const int wait = ctx.limiter.take_submission(who.tenant); wait > 0)
    return ApiError{429, "rate_limited",
                    "tenant '" + who.tenant + "' is over " +
                        std::to_string(ctx.options.tenant_submissions_per_minute) +
                        " submissions per minute",
                    "", wait};
  return std::nullopt;
}

// A compressed body, a body without Content-Length or over `max_body`, or one that would put the
// bodies being received over their limit. An admitted body reserves its length until its request
// is over.
std::optional<ApiError> body_refusal(ApiContext& ctx, std::size_t max_body,
                                     const httplib::Request& req) {
  if (req.has_header("Content-Encoding")) {
    return ApiError{415, "unsupported_encoding",
                    "request bodies must not be compressed (Content-Encoding: " +
                        req.get_header_value("Content-Encoding") + ")",
                    ""};
  }
  if (req.method == "POST" || req.method == "PUT" || req.method == "PATCH") {
    if (!req.has_header("Content-Length")) {
      return ApiError{411, "length_required",
                      "a request body needs Content-Length (chunked uploads are refused)", ""};
    }
    std::size_t length = 0;
    try {
      length = std::stoull(req.get_header_value("Content-Length"));
    } catch (const std::exception&) {
      length = max_body + 1;
    }
    if (length > max_body) {
      return ApiError{413, "too_large",
                      "the body is " + std::to_string(length) + " bytes; the limit is " +
                          std::to_string(ctx.options.max_upload_mb) + " MiB",
                      "height"};
    }
    // Bodies being received at once are bounded: each reserves its length until its request
    // is over (answered, refused or cut off).
    const auto bytes = static_cast<std::int64_t>(length);
    const std::int64_t limit = std::int64_t{ctx.options.max_uploads_in_flight_mb} << 20;
    if (ctx.upload_bytes.fetch_add(bytes) + bytes > limit && bytes > 0) {
      ctx.upload_bytes.fetch_sub(bytes);
      return ApiError{503, "busy",
                      "uploads of " + std::to_string(ctx.options.max_uploads_in_flight_mb) +
                          " MiB are being received already; retry shortly",
                      "", 2};
    }
    HttpFront::at_request_end([&ctx, bytes] { ctx.upload_bytes.fetch_sub(bytes); });
  }
  return std::nullopt;
}

}  // namespace

httplib::Server::HandlerResponse pre_route(ApiContext& ctx, std::size_t max_body,
                                           const httplib::Request& req, httplib::Response& res) {
  using R = httplib::Server::HandlerResponse;
  // A refused body is never read: close the connection rather than parse it as a request.
  const bool body_pending =
      req.has_header("Transfer-Encoding") ||
      (req.has_header("Content-Length")
           ? req.get_header_value("Content-Length") != "0"
           : req.method == "POST" || req.method == "PUT" || req.method == "PATCH");
  auto refuse = [&](const ApiError& e) {
    send_error(res, e);
    if (body_pending) res.set_header("Connection", "close");
    ctx.metrics.count_request(res.status);
    return R::Handled;
  };
  // Who is asking, before any body is read: 401 without a valid token, 403 without the scope.
  const Route* route = match_route(req.method, req.path);
  if (route && route->scope) {
    Principal who;
    try {
      who = caller(ctx, req);
    } catch (const ApiError& e) {
      res.set_header("WWW-Authenticate", "Bearer realm=\"hbake\"");
      return refuse(e);
    }
    if (const auto e = missing_scope(who, *route->scope)) return refuse(*e);
    if (req.method == "POST" && std::string_view(route->path) == "/v1/jobs")
      if (const auto e = submission_refusal(ctx, who)) return refuse(*e);
  }
  if (const auto e = body_refusal(ctx, max_body, req)) return refuse(*e);
  return R::Unhandled;
}

}  // namespace hbake::service
