// Jobs as records: one job (with its ETag, a 304 and the kept body), the paged list, cancel and
// purge.
#include <httplib.h>

#include <charconv>
#include <chrono>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <thread>

#include "service/api_errors.hpp"
#include "service/api_handlers.hpp"
#include "service/api_identity.hpp"
#include "service/api_query.hpp"
#include "service/data_dir.hpp"
#include "service/job_view.hpp"

namespace hbake::service {
namespace {

using nlohmann::json;

// If-None-Match (RFC 9110 13.1.2): "*" or a list of entity tags, compared weakly.
bool none_match(const std::string& header, const std::string& etag) {
  std::size_t pos = 0;
  while (pos < header.size()) {
    std::size_t end = header.find(',', pos);
    if (end == std::string::npos) end = header.size();
    std::string tag = header.substr(pos, end - pos);
    const auto first = tag.find_first_not_of(" \t");
    const auto last = tag.find_last_not_of(" \t");
    tag = first == std::string::npos ? "" : tag.substr(first, last - first + 1);
    if (tag.rfind("W/", 0) == 0) tag.erase(0, 2);
    if (tag == "*" || tag == etag) return true;
    pos = end + 1;
  }
  return false;
}

// queued -> canceled at once (published); the record after the attempt, nullopt if unknown.
std::optional<JobRecord> cancel_if_queued(ApiContext& ctx, const std::string& id) {
  auto after = ctx.store.cancel_queued(id);
  if (after && after->state == JobState::canceled) {
    ctx.hub.publish(id, JobState::canceled, 0.0, "", -1);
    ctx.log.canceled(id);
    if (ctx.notifier) tell_job_ended(*ctx.notifier, *after);
  }
  return after;
}

// DELETE ?purge=true: a finished job's record and files go (204, then 404). A queued job is
// canceled first, at once; a running one is refused (409): its worker still writes into its
// folder, so cancel it and purge once it has stopped.
void purge_job(ApiContext& ctx, const std::string& id, const Principal& who,
               httplib::Response& res) {
  JobRecord job = must_get(ctx, id, who);
  if (job.state == JobState::queued)
    if (auto after = cancel_if_queued(ctx, id)) job = *after;  // or a worker claimed it meanwhile
  if (!is_final(job.state))
    throw ApiError{409, "conflict",
                   "job " + id + " is " + state_name(job.state) +
                       ": cancel it (DELETE without purge) and purge it once it has stopped",
                   ""};
  if (!purge_finished_job(ctx.store, ctx.options.data_dir, id))
    throw ApiError{404, "not_found", "no job '" + id + "'", ""};  // purged meanwhile
  ctx.job_bodies.erase(id);
  res.status = 204;
}

void cancel_job(ApiContext& ctx, const std::string& id, const Principal& who,
                httplib::Response& res) {
  for (int attempt = 0; attempt < 3; ++attempt) {
    JobRecord job = must_get(ctx, id, who);
    if (is_final(job.state))
      throw ApiError{409, "conflict", "job " + id + " already " + state_name(job.state), ""};
    if (job.state == JobState::queued) {
      if (auto after = cancel_if_queued(ctx, id); after && after->state == JobState::canceled) {
        send_json(res, 200, to_api_json(*after));
        return;
      }
      continue;  // a worker claimed it meanwhile: cancel it as a running job
    }
    // Best effort: it stops within one chunk here, or within a second and a chunk on the daemon
    // of the farm that runs it (its next progress write sees the request). A job claimed here a
    // moment ago may not be on its worker yet: try again shortly.
    if (ctx.scheduler.cancel_running(id) ||
        (worker_of(job.owner) != local_worker_id() && ctx.store.request_cancel(id))) {
      send_json(res, 200, to_api_json(job));
      return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  // Still not stoppable here: leave the request in the store, for whichever worker holds it.
  (void)ctx.store.request_cancel(id);
  send_json(res, 200, to_api_json(must_get(ctx, id, who)));
}

}  // namespace

// GET /v1/jobs/{id}: the job's ETag first (a small query); 304 when the caller has that version,
// the cached body when one is kept for it, else the record read, shown and kept.
void get_job(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const Principal who = caller(ctx, req);
  const std::string id = req.matches[1];
  const auto rev = ctx.store.revision(id);
  if (!rev || !who.sees(rev->tenant)) throw ApiError{404, "not_found", "no job '" + id + "'", ""};
  std::string etag = job_etag(rev->seq, rev->rev);
  res.set_header("Cache-Control", "no-cache");  // a client may keep it, but must revalidate
  if (req.has_header("If-None-Match") && none_match(req.get_header_value("If-None-Match"), etag)) {
    res.set_header("ETag", etag);
    res.status = 304;
    return;
  }
  JobBodyCache::Body body = ctx.job_bodies.find(id, etag);
  if (!body) {
    JobRecord job = must_get(ctx, id, who);  // perhaps changed since: its own ETag goes with it
    etag = job_etag(job.seq, job.revision);
    body = std::make_shared<const std::string>(dump_json(to_api_json(std::move(job))));
    ctx.job_bodies.put(id, etag, body);
  }
  res.set_header("ETag", etag);
  res.status = 200;
  res.set_content(*body, "application/json");
}

void list_jobs(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const Principal who = caller(ctx, req);
  std::optional<JobState> state;
  if (const auto v = query_param(req, "state")) {
    state = parse_state(*v);
    if (!state)
      throw ApiError{422, "invalid_argument",
                     "state must be queued, running, succeeded, failed or canceled", "state"};
  }
  // Whole decimal numbers only ("5x", "-1e9" and "" are refused, not read as a prefix). An empty
  // page_token is the first page: a client passing back what the last page said, or a form
  // field left blank (the OpenAPI schema allows the empty string).
  auto whole = [&](const char* name, std::int64_t fallback) {
    const auto param = query_param(req, name);
    if (!param || (param->empty() && std::string_view(name) == "page_token")) return fallback;
    const std::string& v = *param;
    std::int64_t out = 0;
    const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
    if (v.empty() || ec != std::errc() || end != v.data() + v.size() || out < 0)
      throw ApiError{422, "invalid_argument",
                     std::string(name) + " must be a whole number, not '" + v + "'", name};
    return out;
  };
  const std::int64_t limit = whole("limit", 50);
  const std::int64_t before = whole("page_token", 0);
  if (limit < 1 || limit > 500)
    throw ApiError{422, "invalid_argument", "limit must be in [1, 500]", "limit"};
  // One row more than the page: a token only when there is a next page (a last page that
  // happens to be full ends the listing too, not with an empty page after it).
  auto jobs = ctx.store.list(
      state, static_cast<int>(limit) + 1, before,
      who.scope == Scope::admin ? std::nullopt : std::optional<std::string>(who.tenant));
  json next = nullptr;
  if (static_cast<std::int64_t>(jobs.size()) > limit) {
    jobs.resize(static_cast<std::size_t>(limit));
    next = std::to_string(jobs.back().seq);
  }
  json list = json::array();
  for (const auto& j : jobs) list.push_back(to_api_json(j));
  send_json(res, 200, {{"jobs", list}, {"next_page_token", next}});
}

namespace {

// A purge or a cancel that meets a full disk is tried once more with the disk's reserve released
// (disk_reserve.hpp): the requests that free space must work when there is none.
template <class F>
void freeing_space(ApiContext& ctx, F&& request) {
  try {
    request();
  } catch (const Error& e) {
    if (e.code() != ErrorCode::insufficient_storage || !ctx.disk.release()) throw;
    request();
  }
}

}  // namespace

// DELETE /v1/jobs/{id}: cancel, or with ?purge=true purge (any other value than true or false
// is refused: read as "no", it canceled a job the caller meant to remove).
void delete_job(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const Principal who = caller(ctx, req);
  const bool purge = query_flag(req, "purge", false);
  freeing_space(ctx, [&] {
    if (purge)
      purge_job(ctx, req.matches[1], who, res);
    else
      cancel_job(ctx, req.matches[1], who, res);
  });
}

}  // namespace hbake::service
