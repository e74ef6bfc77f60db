// The v1 HTTP API (docs/api.md) on a cpp-httplib server: routes, request limits and the JSON
// error mapping. Every handler converts exceptions exactly once, into {"error": {...}}.
//
// The handlers live by concept in api_*.cpp (api_handlers.hpp lists them); this header is the
// API's face to the daemon and the tests.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "service/api_context.hpp"
#include "service/auth.hpp"
#include "service/job_body_cache.hpp"
#include "service/serve_options.hpp"

namespace httplib {
class Server;
}

namespace hbake::service {

// Method, path template (as docs/openapi.json lists them) and the scope every route needs;
// nullopt: open to anyone (health checks).
struct Route {
  const char* method;
  const char* path;
  std::optional<Scope> scope;
};
const std::vector<Route>& api_routes();
// The route a request's method and path name, or null.
const Route* match_route(const std::string& method, const std::string& path);
// The methods the API takes on `path` ("GET, HEAD, POST"), empty for a path it does not have.
std::string allowed_methods(const std::string& path);

void mount_api(httplib::Server& server, ApiContext& ctx);

// The committed OpenAPI document (docs/openapi.json), embedded at build time.
const char* openapi_document();

}  // namespace hbake::service
