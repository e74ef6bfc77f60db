// The v1 API's route table, and mount_api: each route put on the server with its handler
// (api_handlers.hpp), behind the pre-routing checks and ahead of the error handler.
#include "service/http_api.hpp"

#include <httplib.h>

#include <algorithm>
#include <cctype>
#include <cstddef>
#include <exception>
#include <string>
#include <string_view>

#include "bake/spec.hpp"
#include "common/error.hpp"
#include "service/api_errors.hpp"
#include "service/api_handlers.hpp"
#include "service/api_identity.hpp"
#include "service/web_ui.hpp"

namespace hbake::service {

const std::vector<Route>& api_routes() {
  static const std::vector<Route> routes = {
      {"post", "/v1/jobs", Scope::submit},
      {"post", "/v1/plans", Scope::submit},
      {"get", "/v1/jobs", Scope::read},
      {"get", "/v1/jobs/{id}", Scope::read},
      {"delete", "/v1/jobs/{id}", Scope::submit},
      {"get", "/v1/jobs/{id}/events", Scope::read},
      {"get", "/v1/jobs/{id}/outputs/{file}", Scope::read},
      {"get", "/v1/jobs/{id}/previews/{file}", Scope::read},
      {"get", "/v1/jobs/{id}/height.png", Scope::read},
      {"get", "/v1/jobs/{id}/input", Scope::read},
      {"get", "/v1/jobs/{id}/render.png", Scope::read},
      {"get", "/v1/spec-schema", Scope::read},
      {"get", "/v1/devices", Scope::read},
      {"get", "/v1/openapi.json", Scope::read},
      {"get", "/", std::nullopt},
      {"get", "/web/{file}", std::nullopt},
      {"get", "/livez", std::nullopt},
      {"get", "/readyz", std::nullopt},
      {"get", "/metrics", Scope::read},
  };
  return routes;
}

std::string allowed_methods(const std::string& path) {
  std::string out;
  for (const char* m : {"get", "post", "delete"})
    if (match_route(m, path)) {
      std::string upper = m;
      for (char& ch : upper) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
      out += (out.empty() ? "" : ", ") + upper;
      if (upper == "GET") out += ", HEAD";
    }
  return out;
}

const Route* match_route(const std::string& method_in, const std::string& path) {
  std::string method = method_in == "HEAD" ? "get" : method_in;
  for (char& ch : method) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  for (const Route& r : api_routes()) {
    if (method != r.method) continue;
    // Segment by segment; a {parameter} matches one non-empty segment.
    std::string_view t = r.path, p = path;
    bool same = true;
    while (same && (!t.empty() || !p.empty())) {
      if (t.empty() || p.empty() || t[0] != '/' || p[0] != '/') {
        same = false;
        break;
      }
      t.remove_prefix(1);
      p.remove_prefix(1);
      const auto te = std::min(t.find('/'), t.size()), pe = std::min(p.find('/'), p.size());
      const std::string_view ts = t.substr(0, te), ps = p.substr(0, pe);
      same = ts.size() > 2 && ts.front() == '{' ? !ps.empty() : ts == ps;
      t.remove_prefix(te);
      p.remove_prefix(pe);
    }
    if (same) return &r;
  }
  return nullptr;
}

namespace {

void mount_pre_routing(httplib::Server& server, ApiContext& ctx) {
  const std::size_t max_body = static_cast<std::size_t>(ctx.options.max_upload_mb) << 20;
  // Limits checked before the body is read: cpp-httplib 0.11's own limit only reads
  // Content-Length, and lets chunked and compressed bodies through (STACK.md).
  server.set_pre_routing_handler(
      [&ctx, max_body](const httplib::Request& req, httplib::Response& res) {
        try {
          return pre_route(ctx, max_body, req, res);
        } catch (const Error& e) {  // the store or the token store failing
          send_error(res, from_error(e));
        } catch (const std::exception& e) {
          send_error(res, {500, "internal", e.what(), ""});
        }
        res.set_header("Connection", "close");
        ctx.metrics.count_request(res.status);
        return httplib::Server::HandlerResponse::Handled;
      });
  server.set_payload_max_length(max_body + (1 << 20));
}

// /v1/jobs and /v1/plans, and each job's files, events and renders.
void mount_job_routes(httplib::Server& server, ApiContext& ctx) {
  server.Post("/v1/jobs",
              guarded(ctx, [&ctx](const auto& req, auto& res) { post_job(ctx, req, res); }));
  server.Post("/v1/plans",
              guarded(ctx, [&ctx](const auto& req, auto& res) { post_plan(ctx, req, res); }));
  server.Get("/v1/jobs",
             guarded(ctx, [&ctx](const auto& req, auto& res) { list_jobs(ctx, req, res); }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+))",
             guarded(ctx, [&ctx](const auto& req, auto& res) { get_job(ctx, req, res); }));
  server.Delete(R"(/v1/jobs/([0-9a-zA-Z_-]+))",
                guarded(ctx, [&ctx](const auto& req, auto& res) { delete_job(ctx, req, res); }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+)/events)",
             guarded(ctx, [&ctx](const auto& req, auto& res) {
               stream_events(ctx, req.matches[1], caller(ctx, req), res);
             }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+)/outputs/([0-9a-zA-Z_.-]+))",
             guarded(ctx, [&ctx](const auto& req, auto& res) { get_output(ctx, req, res); }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+)/previews/([0-9a-zA-Z_-]+)\.png)",
             guarded(ctx, [&ctx](const auto& req, auto& res) { get_map_preview(ctx, req, res); }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+)/input)",
             guarded(ctx, [&ctx](const auto& req, auto& res) { get_input(ctx, req, res); }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+)/height\.png)",
             guarded(ctx, [&ctx](const auto& req, auto& res) { get_height(ctx, req, res); }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+)/render\.png)",
             guarded(ctx, [&ctx](const auto& req, auto& res) { get_render(ctx, req, res); }));
}

// The spec schema, the devices, the OpenAPI document, the web page and the health checks.
void mount_daemon_routes(httplib::Server& server, ApiContext& ctx) {
  server.Get("/v1/spec-schema", guarded(ctx, [](const auto&, auto& res) {
               static const std::string schema = spec_schema().dump(1);
               res.set_content(schema, "application/schema+json");
             }));
  server.Get("/v1/devices",
             guarded(ctx, [&ctx](const auto&, auto& res) { list_devices(ctx, res); }));
  server.Get("/v1/openapi.json", guarded(ctx, [](const auto&, auto& res) {
               res.set_content(openapi_document(), "application/json");
             }));
  if (ctx.options.role != Role::worker) mount_web(server);
  server.Get("/livez",
             guarded(ctx, [](const auto&, auto& res) { res.set_content("ok\n", "text/plain"); }));
  server.Get("/readyz", guarded(ctx, [&ctx](const auto&, auto& res) {
               const std::string store_problem = ctx.store.health();
               const std::string disk_problem = ctx.disk.problem();
               const bool ready = ctx.scheduler.ready() && !ctx.draining && store_problem.empty() &&
                                  disk_problem.empty();
               res.status = ready ? 200 : 503;
               const std::string devices_problem = ready ? "" : ctx.scheduler.not_ready_reason();
               res.set_content(ready                      ? "ready\n"
                               : ctx.draining             ? "draining\n"
                               : !store_problem.empty()   ? "store failing: " + store_problem + "\n"
                               : !disk_problem.empty()    ? disk_problem + "\n"
                               : !devices_problem.empty() ? devices_problem + "\n"
                                                          : "starting\n",
                               "text/plain");
             }));
  server.Get("/metrics", guarded(ctx, [&ctx](const auto&, auto& res) {
               res.set_content(
                   ctx.metrics.render(ctx.store.counts(),
                                      ctx.front ? ctx.front->stats() : HttpFront::Stats{},
                                      ctx.scheduler.devices(),
                                      ctx.notifier ? ctx.notifier->counts() : Notifier::Counts{}),
                   "text/plain; version=0.0.4");
             }));
}

// The methods cpp-httplib routes. It answers any other 400 (TRACE and CONNECT after the
// pre-routing handler, the rest from the request line alone, with no path parsed).
bool library_routes(const std::string& method) {
  for (const char* m : {"GET", "HEAD", "POST", "PUT", "DELETE", "OPTIONS", "PATCH"})
    if (method == m) return true;
  return false;
}

// What no handler answered: 405 for a path with another method, 404, and the library's own 413
// and 400, each as a JSON error.
void mount_error_handler(httplib::Server& server, ApiContext& ctx) {
  server.set_error_handler([&ctx](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;  // a handler already answered
    if (res.status == 400 && !req.method.empty() && !library_routes(req.method)) {
      // A method the API has nowhere (TRACE, CONNECT, anything the front let through as a
      // token): 405 with the path's methods, or 404 for a path the API does not have (as for
      // every method). Its headers and body were not read: the connection closes.
      const std::string path =
          req.path.empty() ? req.target.substr(0, req.target.find('?')) : req.path;
      const std::string allow = allowed_methods(path);
      if (allow.empty()) {
        send_error(res, {404, "not_found", "no route " + req.method + " " + path, ""});
      } else {
        res.set_header("Allow", allow);
        send_error(res, {405, "method_not_allowed",
                         req.method + " " + path + ": allowed are " + allow, ""});
      }
      res.set_header("Connection", "close");
    } else if (res.status == 404 && !allowed_methods(req.path).empty() &&
               !match_route(req.method, req.path)) {
      // A path the API has, with a method it does not take there.
      res.set_header("Allow", allowed_methods(req.path));
      send_error(res,
                 {405, "method_not_allowed",
                  req.method + " " + req.path + ": allowed are " + allowed_methods(req.path), ""});
    } else if (res.status == 404) {
      send_error(res, {404, "not_found", "no route " + req.method + " " + req.path, ""});
    } else if (res.status == 413 || res.status == 400) {
      if (res.status == 413)
        send_error(res, {413, "too_large", "the body is over the limit", ""});
      else
        send_error(res, {400, "malformed_request", "the request could not be read", ""});
      // The library stopped reading this request part-way (an over-long header line, a body
      // over the limit): what follows on the connection is not a request boundary. Kept alive,
      // the rest was parsed as more requests, each answered, and a client reusing the connection
      // read those answers as its own (schemathesis: "connection aborted").
      res.set_header("Connection", "close");
    }
    ctx.metrics.count_request(res.status);
  });
}

}  // namespace

void mount_api(httplib::Server& server, ApiContext& ctx) {
  mount_pre_routing(server, ctx);
  mount_job_routes(server, ctx);
  mount_daemon_routes(server, ctx);
  mount_error_handler(server, ctx);
}

}  // namespace hbake::service
