// The v1 API's handlers, each defined in the file of its concept, for mount_api (http_api.cpp)
// to put on the routes. A route's handler may throw: the `guarded` wrapper (api_errors.hpp)
// answers for it; what pre_route throws, the pre-routing handler answers.
#pragma once

#include <httplib.h>

#include <cstddef>
#include <string>

#include "service/api_context.hpp"

namespace hbake::service {

// api_admission.cpp: the checks made from the request line and headers alone, before any body
// is read: who is asking, the submission limits, the body's size and encoding. Handled: answered
// (and refused).
httplib::Server::HandlerResponse pre_route(ApiContext& ctx, std::size_t max_body,
                                           const httplib::Request& req, httplib::Response& res);

// api_submissions.cpp: POST /v1/plans (what a job would run, nothing stored) and POST /v1/jobs.
void post_plan(ApiContext& ctx, const httplib::Request& req, httplib::Response& res);
void post_job(ApiContext& ctx, const httplib::Request& req, httplib::Response& res);

// api_jobs.cpp: GET /v1/jobs/{id} (ETag, 304), GET /v1/jobs (pages), DELETE /v1/jobs/{id}
// (cancel, or with ?purge=true purge).
void get_job(ApiContext& ctx, const httplib::Request& req, httplib::Response& res);
void list_jobs(ApiContext& ctx, const httplib::Request& req, httplib::Response& res);
void delete_job(ApiContext& ctx, const httplib::Request& req, httplib::Response& res);

// api_events.cpp: GET /v1/jobs/{id}/events, the job's server-sent events.
void stream_events(ApiContext& ctx, const std::string& id, const Principal& who,
                   httplib::Response& res);

// api_files.cpp: GET /v1/jobs/{id}/outputs/{file}, GET /v1/jobs/{id}/previews/{map}.png and
// GET /v1/jobs/{id}/input.
void get_output(ApiContext& ctx, const httplib::Request& req, httplib::Response& res);
void get_input(ApiContext& ctx, const httplib::Request& req, httplib::Response& res);
void get_map_preview(ApiContext& ctx, const httplib::Request& req, httplib::Response& res);

// api_renders.cpp: GET /v1/jobs/{id}/height.png and GET /v1/jobs/{id}/render.png.
void get_height(ApiContext& ctx, const httplib::Request& req, httplib::Response& res);
void get_render(ApiContext& ctx, const httplib::Request& req, httplib::Response& res);

// api_devices.cpp: GET /v1/devices.
void list_devices(ApiContext& ctx, httplib::Response& res);

}  // namespace hbake::service
