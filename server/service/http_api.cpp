#include "service/http_api.hpp"

#include "service/scheduler.hpp"

#include <httplib.h>

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <thread>
#include <vector>

#include "bake/map_file.hpp"
#include "bake/maps.hpp"
#include "bake/pipeline.hpp"
#include "bake/planner.hpp"
#include "bake/preview.hpp"
#include "bake/render.hpp"
#include "bake/spec.hpp"
#include "common/durable_file.hpp"
#include "common/error.hpp"
#include "common/sha256.hpp"
#include "io/height_reader.hpp"
#include "io/map_writer.hpp"
#include "service/data_dir.hpp"
#include "service/http_front.hpp"
#include "service/job_view.hpp"
#include "service/web_ui.hpp"

namespace hbake::service {
namespace {

using nlohmann::json;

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
std::string dump_json(const json& body) {
  return body.dump(-1, ' ', false, json::error_handler_t::replace);
}

void send_json(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(dump_json(body), "application/json");
}

void send_error(httplib::Response& res, const ApiError& e) {
  json err = {{"code", e.code}, {"message", e.message}};
  if (!e.field.empty()) err["field"] = e.field;
  if (e.retry_after > 0) res.set_header("Retry-After", std::to_string(e.retry_after));
  send_json(res, e.status, {{"error", err}});
}

// hbake::Error from the engine, spec parser or image decoder -> HTTP (docs/api.md).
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
    default:
      return {500, "internal", e.what(), ""};
  }
}

// Runs a handler; whatever it throws becomes one JSON error answer.
template <class F>
auto guarded(ApiContext& ctx, F f) {
  return [&ctx, f](const httplib::Request& req, httplib::Response& res) {
    try {
      // A worker serves its health and metrics only: jobs go through the farm's API daemons.
      if (ctx.options.role == "worker" && req.path.rfind("/v1/", 0) == 0)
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

// The caller of `req`: with --auth none the anonymous admin; otherwise its bearer token's
// principal (the pre-routing check has refused requests without a valid one).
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

// Request text as valid UTF-8: invalid bytes become U+FFFD.
std::string as_utf8(const std::string& s) {
  return json::parse(json(s).dump(-1, ' ', false, json::error_handler_t::replace))
      .get<std::string>();
}

std::string new_job_id() {
  static thread_local std::mt19937_64 rng{std::random_device{}()};
  static constexpr char kHex[] = "0123456789abcdef";
  std::string id;
  std::uint64_t v = rng();
  for (int i = 0; i < 16; ++i, v >>= 4) id.push_back(kHex[v & 15]);
  return id;
}

// Another tenant's job does not exist for the caller.
JobRecord must_get(ApiContext& ctx, const std::string& id, const Principal& who) {
  auto job = ctx.store.get(id);
  if (!job || !who.sees(job->tenant)) throw ApiError{404, "not_found", "no job '" + id + "'", ""};
  return std::move(*job);
}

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

// The multipart body POST /v1/jobs and POST /v1/plans share: parts 'spec' (JSON text, optional)
// and 'height' (the image, with a filename), the spec validated.
struct Submission {
  BakeSpec spec;
  std::string filename;  // the height part's, as valid UTF-8 ("height" when it has none)
  std::string_view content;
  // The optional 'albedo' part (scene.interreflection.albedo "map").
  std::string albedo_filename;
  std::optional<std::string_view> albedo;

  std::span<const std::byte> height_bytes() const { return as_bytes_of(content); }
  static std::span<const std::byte> as_bytes_of(std::string_view v) {
    return {reinterpret_cast<const std::byte*>(v.data()), v.size()};
  }
};

Submission read_submission(const httplib::Request& req, const std::string& route) {
  if (!req.is_multipart_form_data())
    throw ApiError{400, "malformed_request",
                   route + " wants multipart/form-data with parts 'spec' and 'height'", ""};
  if (!req.has_file("height"))
    throw ApiError{400, "malformed_request", "the 'height' part (the image) is missing", "height"};
  json spec_json = json::object();
  if (req.has_file("spec")) {
    const std::string text = req.get_file_value("spec").content;
    try {
      spec_json = json::parse(text);
    } catch (const json::parse_error& e) {
      throw ApiError{400, "malformed_request", std::string("spec is not JSON: ") + e.what(),
                     "spec"};
    }
  }
  Submission sub{parse_spec(spec_json), "", {}, "", std::nullopt};
  // An image part's filename is metadata (and names the format when the bytes do not): kept as
  // UTF-8, invalid bytes replaced, so every record and answer that shows it serialises.
  auto image_part = [&](const std::string& part, std::string& filename) {
    const auto& file = req.files.find(part)->second;
    if (file.filename.size() > 255)
      throw ApiError{422, "invalid_argument", "the " + part + " part's filename is over 255 bytes",
                     part};
    filename = file.filename.empty() ? part : as_utf8(file.filename);
    return std::string_view(file.content);
  };
  sub.content = image_part("height", sub.filename);
  if (req.has_file("albedo")) sub.albedo = image_part("albedo", sub.albedo_filename);
  return sub;
}

// The albedo part decoded (one channel: RGB as Rec. 709 luminance), or nothing without one.
std::optional<HeightField> read_albedo(const ApiContext& ctx, const Submission& sub) {
  if (!sub.albedo) return std::nullopt;
  io::ReadOptions read;
  read.max_pixels = ctx.options.max_pixels;
  try {
    return io::read_height_memory(Submission::as_bytes_of(*sub.albedo), sub.albedo_filename, read);
  } catch (const Error& e) {  // name the part, not the height's field
    throw Error(e.code(), std::string("albedo: ") + e.what(), "albedo");
  }
}

// POST /v1/plans: what a job with this body would run and why, with its cost; nothing baked,
// nothing stored (the image is decoded: the map's slopes decide what can be skipped).
void post_plan(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  caller(ctx, req);
  const Submission sub = read_submission(req, "POST /v1/plans");
  io::ReadOptions read;
  read.channel = sub.spec.channel;
  read.max_pixels = ctx.options.max_pixels;
  const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(sub.content.data()),
                                         sub.content.size());
  const HeightField field = io::read_height_memory(bytes, sub.filename, read);
  const std::optional<HeightField> albedo = read_albedo(ctx, sub);
  send_json(res, 200, plan_for(field, sub.spec, albedo ? &*albedo : nullptr));
}

// Whether a device of this daemon, or with a shared store of a live daemon of its farm (as its
// last heartbeat listed them), matches a spec's `device`: "any", an id, a kind or "host/id".
bool can_run_in_farm(ApiContext& ctx, const std::string& constraint) {
  if (ctx.scheduler.can_run(constraint)) return true;
  if (!ctx.store.shared()) return false;
  const auto lease =
      std::chrono::milliseconds(static_cast<std::int64_t>(ctx.options.lease_seconds * 1000));
  for (const auto& w : ctx.store.workers(lease)) {
    if (!w.info.contains("devices") || !w.info["devices"].is_array()) continue;
    for (const auto& d : w.info["devices"]) {
      if (!d.is_object()) continue;
      const std::string id = d.value("id", "");
      if (constraint == id || constraint == d.value("kind", "") ||
          constraint == qualified_device(w.id, id))
        return true;
    }
  }
  return false;
}

void post_job(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const Principal who = caller(ctx, req);
  if (ctx.draining)
    throw ApiError{503, "draining", "the daemon is shutting down; retry elsewhere or later", "", 5};
  const Submission sub = read_submission(req, "POST /v1/jobs");
  const BakeSpec& spec = sub.spec;
  if (!can_run_in_farm(ctx, spec.device))
    throw ApiError{503, "no_device",
                   "no device here" +
                       std::string(ctx.store.shared() ? " or in the farm" : "") +
                       " can run device '" + spec.device + "'",
                   "device"};

  // Everything that can refuse the request without its pixels comes first: an idempotent
  // replay or a full queue never pays for a decode.
  const std::string& filename = sub.filename;
  const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(sub.content.data()),
                                         sub.content.size());
  const std::string input_sha = sha256_hex(bytes);
  json input = {{"filename", filename}, {"bytes", sub.content.size()}, {"sha256", input_sha}};
  if (sub.albedo)
    input["albedo"] = {{"filename", sub.albedo_filename},
                       {"bytes", sub.albedo->size()},
                       {"sha256", sha256_hex(Submission::as_bytes_of(*sub.albedo))}};
  const json normalised = spec.to_json();
  JobRecord job;
  job.id = new_job_id();
  job.priority = spec.priority;
  job.created_at = utc_now();
  job.spec = normalised;
  job.device_constraint = spec.device;
  job.tenant = who.tenant;
  job.idempotency_key = req.get_header_value("Idempotency-Key");
  if (job.idempotency_key.size() > 255)
    throw ApiError{422, "invalid_argument", "Idempotency-Key is over 255 bytes", "Idempotency-Key"};
  job.request_hash = request_hash(normalised, inputs_digest(input));

  // Same key, same request: the first job. Same key, another request: refused.
  auto answer_existing = [&](const JobRecord& existing) {
    if (!same_request(existing.request_hash, normalised, inputs_digest(input)))
      throw ApiError{422, "idempotency_mismatch",
                     "Idempotency-Key '" + job.idempotency_key +
                         "' was used for a different request (job " + existing.id + ")",
                     "Idempotency-Key"};
    res.set_header("Location", "/v1/jobs/" + existing.id);
    send_json(res, 200, to_api_json(existing));
  };
  if (!job.idempotency_key.empty())
    if (auto existing = ctx.store.find_by_idempotency_key(job.idempotency_key, job.tenant)) {
      answer_existing(*existing);
      return;
    }
  if (ctx.store.count(JobState::queued, std::nullopt) >= ctx.options.max_queue)
    throw ApiError{429, "queue_full",
                   "the queue holds " + std::to_string(ctx.options.max_queue) + " jobs", "", 5};
  if (ctx.limiter.max_queued() > 0 &&
      ctx.store.count(JobState::queued, job.tenant) >= ctx.limiter.max_queued())
    throw ApiError{429, "tenant_queue_full",
                   "tenant '" + job.tenant + "' has " + std::to_string(ctx.limiter.max_queued()) +
                       " jobs queued, its limit",
                   "", 10};

  io::ReadOptions read;
  read.channel = spec.channel;
  read.max_pixels = ctx.options.max_pixels;
  // Decoded in full now, so a bad image is refused at submission, never half-way in a worker.
  const HeightField field = io::read_height_memory(bytes, filename, read);
  const std::optional<HeightField> albedo = read_albedo(ctx, sub);
  job.input = input;
  job.input["width"] = field.width;
  job.input["height"] = field.height;
  job.plan = plan_for(field, spec, albedo ? &*albedo : nullptr);  // check_albedo refuses here

  // The folder (job.json and the input) is durable before the record is: a crash in between
  // leaves an orphan folder, never a job without its input. A failed write or insert (a full
  // disk: 507) leaves no folder.
  std::optional<std::span<const std::byte>> albedo_bytes;
  if (sub.albedo) albedo_bytes = Submission::as_bytes_of(*sub.albedo);
  write_job_folder(ctx.options.data_dir, job, bytes, albedo_bytes);
  std::optional<JobRecord> inserted;
  try {
    inserted = ctx.store.insert_or_get(job);
  } catch (...) {
    discard_job_folder(ctx.options.data_dir, job.id);
    throw;
  }
  const JobRecord& stored = *inserted;
  if (stored.id != job.id) {  // the same key arrived twice at once: the other one won
    remove_job_folder(ctx.options.data_dir, job.id);
    answer_existing(stored);
    return;
  }
  ctx.hub.publish(stored.id, JobState::queued, 0.0, "", -1);
  ctx.scheduler.notify();
  res.set_header("Location", "/v1/jobs/" + stored.id);
  send_json(res, 202, to_api_json(stored));
}

void list_jobs(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const Principal who = caller(ctx, req);
  std::optional<JobState> state;
  if (req.has_param("state")) {
    state = parse_state(req.get_param_value("state"));
    if (!state)
      throw ApiError{422, "invalid_argument",
                     "state must be queued, running, succeeded, failed or canceled", "state"};
  }
  // Whole decimal numbers only ("5x", "-1e9" and "" are refused, not read as a prefix).
  auto whole = [&](const char* name, std::int64_t fallback) {
    if (!req.has_param(name)) return fallback;
    const std::string v = req.get_param_value(name);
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

// queued -> canceled at once (published); the record after the attempt, nullopt if unknown.
std::optional<JobRecord> cancel_if_queued(ApiContext& ctx, const std::string& id) {
  auto after = ctx.store.cancel_queued(id);
  if (after && after->state == JobState::canceled)
    ctx.hub.publish(id, JobState::canceled, 0.0, "", -1);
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

// 409 unless the job succeeded: `what` ("outputs", "previews", "renders") exist once it did.
void require_succeeded(const JobRecord& job, const char* what) {
  if (job.state != JobState::succeeded)
    throw ApiError{
        409, "conflict",
        "job " + job.id + " is " + state_name(job.state) + "; " + what + " exist once it succeeded",
        ""};
}

// The file and SHA-256 a job lists for `map` (empty when it has no such map).
std::pair<std::string, std::string> listed_map(const JobRecord& job, const std::string& map) {
  for (const auto& o : job.outputs)
    if (o.value("map", "") == map) return {o.value("file", ""), o.value("sha256", "")};
  return {};
}

// A succeeded job's files never change: an ETag made from the stored file's SHA-256 and
// `Cache-Control: immutable`; true (304 sent, nothing else to do) when the caller has it.
bool not_modified(const httplib::Request& req, httplib::Response& res, const std::string& etag) {
  res.set_header("ETag", etag);
  res.set_header("Cache-Control", "private, max-age=31536000, immutable");
  if (req.get_header_value("If-None-Match") != etag) return false;
  res.status = 304;
  return true;
}

// preview.png of a job baked with spec `preview: true` (bake/preview.hpp), as stored.
void get_preview(ApiContext& ctx, const std::string& id, const Principal& who,
                 httplib::Response& res) {
  const JobRecord job = must_get(ctx, id, who);
  require_succeeded(job, "outputs");
  bool listed = false;
  for (const auto& o : job.outputs) listed = listed || o.value("file", "") == "preview.png";
  if (!listed)
    throw ApiError{404, "not_found",
                   "job " + id + " has no preview (submit it with \"preview\": true)", ""};
  std::ifstream in(output_path(ctx.options.data_dir, id, job.attempts, "preview.png"),
                   std::ios::binary);
  if (!in) throw ApiError{500, "internal", "preview of job " + id + " is missing", ""};
  res.set_content(std::string{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()},
                  "image/png");
}

// Sends a file as it is on disk, in pieces (never the whole file in memory), with its length
// known up front so that a Range request is answered 206 with only those bytes. The file is
// opened before the headers go out: a missing one is a 500 with a body, not a cut connection.
void stream_file(const std::filesystem::path& path, const char* type, const std::string& id,
                 httplib::Response& res) {
  auto in = std::make_shared<std::ifstream>(path, std::ios::binary);
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (!*in || ec) throw ApiError{500, "internal", "output file of job " + id + " is missing", ""};
  res.set_content_provider(static_cast<std::size_t>(size), type,
                           [in](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
                             constexpr std::size_t kPiece = 256 << 10;
                             std::vector<char> buffer(std::min(length, kPiece));
                             in->clear();
                             in->seekg(static_cast<std::streamoff>(offset));
                             in->read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
                             const auto got = static_cast<std::size_t>(in->gcount());
                             // A file cut short under us (it never is: outputs are immutable) ends
                             // the response.
                             return got > 0 && sink.write(buffer.data(), got);
                           });
}

// A file derived from a stored output (a conversion, a preview) is made once, kept beside the
// outputs (out/converted/<name>, gone with the job) and streamed from there like a stored file.
// Were it not kept (a full disk), it is sent from memory: the caller gets it either way.
template <class Make>
void send_derived(const std::filesystem::path& stored_path, const std::string& name,
                  const char* type, const std::string& id, httplib::Response& res, Make make) {
  const auto derived = stored_path.parent_path() / "converted" / name;
  std::error_code ec;
  if (std::filesystem::is_regular_file(derived, ec)) return stream_file(derived, type, id, res);
  const std::vector<std::byte> bytes = make();
  try {
    std::filesystem::create_directories(derived.parent_path());
    write_file_atomically(derived.string(), bytes);
  } catch (const std::exception&) {
    // Not kept (no space, read-only): this request still gets it, the next makes it again.
  }
  res.set_content(std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size()), type);
}

// GET /v1/jobs/{id}/outputs/{map}.{exr,png,tif}: the stored file when it is in that format,
// otherwise the stored map converted through the map table (bake/map_file.hpp), so every URL a
// job lists and every format of every map answers. `?format=exr|png16|tiff16` (older clients)
// picks the format too.
void get_output(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1], name = req.matches[2];
  const Principal who = caller(ctx, req);
  if (name == "preview.png") return get_preview(ctx, id, who, res);
  const JobRecord job = must_get(ctx, id, who);
  if (name == "manifest.json") {  // the bake's manifest, as the one-shot bake writes it
    require_succeeded(job, "outputs");
    res.set_header("Cache-Control", "private, max-age=31536000, immutable");
    return stream_file(output_path(ctx.options.data_dir, id, job.attempts, "manifest.json"),
                       "application/json", id, res);
  }
  const auto dot = name.rfind('.');
  const MapDescriptor* map = dot == std::string::npos ? nullptr : find_map(name.substr(0, dot));
  std::optional<io::FileFormat> target = format_of_file(name);
  if (!map || !target || name.substr(dot) != io::file_extension(*target))
    throw ApiError{404, "not_found",
                   "no output '" + name +
                       "': outputs are {map}.exr, {map}.png, {map}.tif, preview.png and "
                       "manifest.json",
                   ""};
  if (req.has_param("format")) {
    const std::string f = req.get_param_value("format");
    if (f == "png16")
      target = io::FileFormat::png16;
    else if (f == "tiff16")
      target = io::FileFormat::tiff16;
    else if (f == "exr")
      target = io::FileFormat::exr;
    else
      throw ApiError{422, "invalid_argument", "format must be exr, png16 or tiff16", "format"};
  }
  require_succeeded(job, "outputs");
  const auto listed = listed_map(job, map->name);
  const std::string &file = listed.first, &sha256 = listed.second;
  if (file.empty())
    throw ApiError{404, "not_found", "job " + id + " has no map '" + map->name + "'", ""};
  // A succeeded job's maps never change: the ETag is the stored file's SHA-256 (with the target
  // format for a conversion, itself a pure function of the stored bytes), and a caller that has
  // it gets 304 without the file being read.
  const bool stored = format_of_file(file) == target;
  const std::string etag =
      "\"" + sha256 + (stored ? "" : std::string("-") + (io::file_extension(*target) + 1)) + "\"";
  if (!sha256.empty() && not_modified(req, res, etag)) return;
  const auto stored_path = output_path(ctx.options.data_dir, id, job.attempts, file);
  if (stored) return stream_file(stored_path, content_type(*target), id, res);
  send_derived(stored_path, name, content_type(*target), id, res, [&] {
    std::ifstream in(stored_path, std::ios::binary);
    if (!in) throw ApiError{500, "internal", "output file of job " + id + " is missing", ""};
    const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    return convert_map_file(std::as_bytes(std::span(bytes.data(), bytes.size())), file, map->kind,
                            parse_spec(job.spec), *target)
        .bytes;
  });
}

// GET /v1/jobs/{id}/previews/{map}.png: the map's tile of the job preview, alone (at most
// kPreviewTile texels on the longer side, coloured as the preview colours it), for pages that
// show every map without fetching whole files. Kept like a conversion.
void get_map_preview(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1], map_name_part = req.matches[2];
  const JobRecord job = must_get(ctx, id, caller(ctx, req));
  const MapDescriptor* map = find_map(map_name_part);
  if (!map)
    throw ApiError{404, "not_found", "no map '" + map_name_part + "' (the map table's names)", ""};
  require_succeeded(job, "previews");
  const auto listed = listed_map(job, map->name);
  const std::string &file = listed.first, &sha256 = listed.second;
  if (file.empty())
    throw ApiError{404, "not_found", "job " + id + " has no map '" + map->name + "'", ""};
  const std::string etag = "\"" + sha256 + "-preview\"";
  if (!sha256.empty() && not_modified(req, res, etag)) return;
  const auto stored_path = output_path(ctx.options.data_dir, id, job.attempts, file);
  send_derived(stored_path, std::string("preview-") + map->name + ".png", "image/png", id, res,
               [&] {
                 MapImage baked = read_map_file(stored_path, map->kind);
                 baked.name = map->name;
                 return io::encode_map(map_preview(baked),
                                       {io::FileFormat::png16, io::PixelType::half, "zip"});
               });
}

// The texels a ground-truth render may cost: each is a reference horizon walk on the CPU, in the
// request's thread, searched at most kGroundTruthReachWidths map widths far (a flat row under
// a grazing light walks that far): a few seconds at worst.
constexpr std::int64_t kGroundTruthMaxTexels = std::int64_t{512} * 512;
constexpr double kGroundTruthReachWidths = 2.0;
// render.png and height.png decode images and shade on the CPU in the handler's thread: at most
// this many at once, the rest 503 with Retry-After (the handler threads stay free for the API).
constexpr int kMaxRenders = 2;

// A slot for a render, released when it goes out of scope; 503 busy when none is free.
class RenderSlot {
 public:
  explicit RenderSlot(ApiContext& ctx) : ctx_(ctx) {
    if (ctx_.renders.fetch_add(1) >= kMaxRenders) {
      ctx_.renders.fetch_sub(1);
      throw ApiError{503, "busy",
                     std::to_string(kMaxRenders) + " renders are being made; retry shortly", "", 1};
    }
  }
  ~RenderSlot() { ctx_.renders.fetch_sub(1); }
  RenderSlot(const RenderSlot&) = delete;
  RenderSlot& operator=(const RenderSlot&) = delete;

 private:
  ApiContext& ctx_;
};

double query_number(const httplib::Request& req, const char* key, double fallback) {
  if (!req.has_param(key)) return fallback;
  const std::string v = req.get_param_value(key);
  double x = 0;
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
  if (ec != std::errc() || end != v.data() + v.size() || !std::isfinite(x))
    throw ApiError{422, "invalid_argument",
                   std::string(key) + " must be a number of degrees, got '" + v + "'", key};
  return x;
}

void send_png(httplib::Response& res, const MapImage& image) {
  const auto bytes = io::encode_map(image, {io::FileFormat::png16, io::PixelType::half, "zip"});
  res.set_header("Cache-Control", "no-cache");
  res.set_content(std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                  "image/png");
}

// GET /v1/jobs/{id}/height.png: the job's height field as its bake read it (the spec's channel),
// 16-bit gray over [lo, hi] = [0, 1], widened to the field's range when it leaves it (float
// images); X-Hbake-Height-Range: "lo hi". Height h = lo + v (hi - lo), in units of depth.
void get_height(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1];
  const JobRecord job = must_get(ctx, id, caller(ctx, req));
  const RenderSlot slot(ctx);
  const HeightField field = read_request_height(
      job_pipeline_request(ctx.options.data_dir, job, ctx.options.max_pixels, job.attempts));
  float lo = 0.0f, hi = 1.0f;
  for (float h : field.values) {
    lo = std::min(lo, h);
    hi = std::max(hi, h);
  }
  MapImage out;
  out.name = "height";
  out.width = field.width;
  out.height = field.height;
  out.channel_names = {"Y"};
  out.pixels.resize(field.values.size());
  for (std::size_t i = 0; i < out.pixels.size(); ++i)
    out.pixels[i] = (field.values[i] - lo) / (hi - lo);
  char range[64];
  std::snprintf(range, sizeof range, "%.9g %.9g", lo, hi);
  out.attributes["hbake:height_range"] = range;
  res.set_header("X-Hbake-Height-Range", range);
  send_png(res, out);
}

// GET /v1/jobs/{id}/render.png?method=M&elevation=E&azimuth=A: the lit render of METHOD 5 under
// a distant light (degrees, tangent frame), as server/bake/render computes it, 16-bit gray
// clamped to [0, 1]: `normal`, `bent_normal` (with ao), `rnm`, `shadowed_normal` from the job's
// maps (a succeeded job that baked them), `ground_truth` from its height field (exact reference
// horizons within kGroundTruthReachWidths widths; maps of at most kGroundTruthMaxTexels).
void get_render(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1];
  const JobRecord job = must_get(ctx, id, caller(ctx, req));
  const std::string name =
      req.has_param("method") ? req.get_param_value("method") : "shadowed_normal";
  const auto method = render::method_from_name(name);
  if (!method)
    throw ApiError{422, "invalid_argument",
                   "method must be normal, bent_normal, rnm, shadowed_normal or ground_truth, "
                   "got '" +
                       name + "'",
                   "method"};
  const double elevation = query_number(req, "elevation", kPreviewElevationDeg);
  const double azimuth = query_number(req, "azimuth", kPreviewAzimuthDeg);
  if (!(elevation >= 0.0 && elevation <= 90.0))
    throw ApiError{422, "invalid_argument", "elevation must be 0-90 degrees", "elevation"};
  if (*method == render::Method::ground_truth) {
    // The size from the record, before anything is decoded.
    const std::int64_t w = job.input.value("width", std::int64_t{0}),
                       h = job.input.value("height", std::int64_t{0});
    if (w * h > kGroundTruthMaxTexels)
      throw ApiError{413, "too_large",
                     "the ground truth is rendered for maps of at most 512 x 512 texels (" +
                         std::to_string(kGroundTruthMaxTexels) + "); this one is " +
                         std::to_string(w) + " x " + std::to_string(h),
                     "method"};
    const RenderSlot slot(ctx);
    const auto request =
        job_pipeline_request(ctx.options.data_dir, job, ctx.options.max_pixels, job.attempts);
    const HeightField field = read_request_height(request);
    return send_png(
        res, render_ground_truth(field, request.spec, elevation, azimuth, kGroundTruthReachWidths));
  }
  require_succeeded(job, "renders");
  std::optional<std::filesystem::path> dir;
  for (MapKind kind : render_inputs(*method)) {
    const std::string file = listed_map(job, map_name(kind)).first;
    if (file.empty())
      throw ApiError{
          404, "not_found",
          "job " + id + " has no map '" + map_name(kind) + "': the " + name + " render reads it",
          "method"};
    dir = output_path(ctx.options.data_dir, id, job.attempts, file).parent_path();
  }
  const RenderSlot slot(ctx);
  send_png(res, render_map_files(*dir, *method, elevation, azimuth));
}

// SSE: the current state at once, then every change until the job ends; `: keepalive` each
// second of silence. Never blocks longer than one second, and ends on shutdown.
void stream_events(ApiContext& ctx, const std::string& id, const Principal& who,
                   httplib::Response& res) {
  const JobRecord job = must_get(ctx, id, who);
  if (ctx.streams.fetch_add(1) >= ctx.options.max_streams) {
    ctx.streams.fetch_sub(1);
    throw ApiError{503, "too_many_streams", "too many event streams open; poll the job instead", "",
                   2};
  }
  struct StreamState {
    std::uint64_t seen = 0;
    bool sent_initial = false;
    bool done = false;
    JobState last_state = JobState::queued;  // the last state sent
    double last_fraction = -1;               // the highest progress sent
  };
  auto state = std::make_shared<StreamState>();
  res.set_header("Cache-Control", "no-store");
  res.set_chunked_content_provider(
      "text/event-stream",
      [&ctx, id, state, first = job](std::size_t, httplib::DataSink& sink) {
        auto send = [&](const char* event, const json& data) {
          const std::string msg =
              std::string("event: ") + event + "\ndata: " + data.dump() + "\n\n";
          return sink.write(msg.data(), msg.size());
        };
        if (!state->sent_initial) {
          state->sent_initial = true;
          // Current state from the store; later events come from the hub: only those newer
          // than what the store already reflects.
          state->seen = ctx.hub.latest(id);
          const auto now = ctx.store.get(id).value_or(first);
          if (!send("state", {{"id", id}, {"state", state_name(now.state)}})) return false;
          state->last_state = now.state;
          if (is_final(now.state)) {
            sink.done();
            return true;
          }
          if (now.state == JobState::running && now.progress > 0) {
            state->last_fraction = now.progress;
            if (!send("progress", {{"fraction", now.progress}, {"stage", now.stage}})) return false;
          }
          return true;
        }
        if (state->done || ctx.hub.stopping()) {
          sink.done();
          return !ctx.hub.stopping();
        }
        const auto events = ctx.hub.wait(id, state->seen, std::chrono::milliseconds(1000));
        if (events.empty()) {
          // The hub forgets a finished job after a while: the store has its final state (or
          // no record at all once the job is purged).
          const auto now = ctx.store.get(id);
          if (!now || is_final(now->state)) {
            state->done = true;
            if (now && !send("state", {{"id", id}, {"state", state_name(now->state)}}))
              return false;
            sink.done();
            return true;
          }
          // A job another daemon of the farm claimed or runs: its changes reach this daemon
          // only through the store, which its worker writes at most a second apart.
          bool sent = false;
          if (now->state != state->last_state) {
            state->last_state = now->state;
            if (!send("state", {{"id", id}, {"state", state_name(now->state)}})) return false;
            sent = true;
          }
          if (now->state == JobState::running && now->progress > state->last_fraction) {
            state->last_fraction = now->progress;
            if (!send("progress", {{"fraction", now->progress},
                                   {"stage", now->stage},
                                   {"eta_seconds", now->eta_seconds < 0 ? json(nullptr)
                                                                        : json(now->eta_seconds)}}))
              return false;
            sent = true;
          }
          if (sent) return true;
          const std::string keepalive = ": keepalive\n\n";
          return sink.write(keepalive.data(), keepalive.size());
        }
        for (const auto& e : events) {
          state->seen = e.version;
          bool ok = true;
          if (e.state_change || is_final(e.state)) {
            // Not again when the store already showed this state (see below).
            if (e.state != state->last_state || is_final(e.state)) {
              state->last_state = e.state;
              ok = send("state", {{"id", id}, {"state", state_name(e.state)}});
            }
          } else {
            state->last_fraction = std::max(state->last_fraction, e.fraction);
            ok = send("progress",
                      {{"fraction", e.fraction},
                       {"stage", e.stage},
                       {"eta_seconds", e.eta_seconds < 0 ? json(nullptr) : json(e.eta_seconds)}});
          }
          if (!ok) return false;
          if (is_final(e.state)) {
            state->done = true;
            sink.done();
            return true;
          }
        }
        return true;
      },
      [&ctx](bool) { ctx.streams.fetch_sub(1); });
}

// This daemon's devices first, live; then those of the other daemons sharing the store, as their
// last heartbeat (at most a lease old) described them. A device is named farm-wide by its
// worker's host and its id ("host/pocl:0", `qualified_id`).
void list_devices(ApiContext& ctx, httplib::Response& res) {
  const std::string me = local_worker_id();
  auto entry = [](const std::string& worker, const std::string& id, const std::string& name,
                  const std::string& kind, const std::string& state, const std::string& job) {
    return json{{"id", id},
                {"name", name},
                {"kind", kind},
                {"state", state},
                {"job", job.empty() ? json(nullptr) : json(job)},
                {"worker", worker},
                {"qualified_id", qualified_device(worker, id)}};
  };
  json list = json::array();
  for (const auto& d : ctx.scheduler.devices())
    list.push_back(entry(me, d.id, d.name, d.kind,
                         !d.ready        ? "starting"
                         : d.job.empty() ? "idle"
                                         : "busy",
                         d.job));
  const auto lease =
      std::chrono::milliseconds(static_cast<std::int64_t>(ctx.options.lease_seconds * 1000));
  for (const auto& w : ctx.store.workers(lease)) {
    if (w.id == me || !w.info.contains("devices") || !w.info["devices"].is_array()) continue;
    for (const auto& d : w.info["devices"]) {
      if (!d.is_object()) continue;
      const std::string job = d.value("job", std::string());
      list.push_back(entry(w.id, d.value("id", std::string()), d.value("name", std::string()),
                           d.value("kind", std::string()),
                           !d.value("ready", false) ? "starting"
                           : job.empty()            ? "idle"
                                                    : "busy",
                           job));
    }
  }
  send_json(res, 200, {{"devices", list}});
}

}  // namespace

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

// The checks made from the request line and headers alone, before any body is read: who is
// asking, the submission limits, the body's size and encoding. Handled: answered (and refused).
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
    if (!who.allows(*route->scope))
      return refuse({403, "forbidden",
                     std::string("this route needs a token with scope '") +
                         scope_name(*route->scope) + "'; this one has '" + scope_name(who.scope) +
                         "'",
                     ""});
    if (req.method == "POST" && std::string_view(route->path) == "/v1/jobs") {
      if (ctx.draining)
        return refuse(
            {503, "draining", "the daemon is shutting down; retry elsewhere or later", "", 5});
      // The queue limits, before the body is read (post_job checks them again, atomically
      // enough: a few over the limit at once is harmless).
      if (ctx.store.count(JobState::queued, std::nullopt) >= ctx.options.max_queue)
        return refuse({429, "queue_full",
                       "the queue holds " + std::to_string(ctx.options.max_queue) + " jobs", "",
                       5});
      if (ctx.limiter.max_queued() > 0 &&
          ctx.store.count(JobState::queued, who.tenant) >= ctx.limiter.max_queued())
        return refuse({429, "tenant_queue_full",
                       "tenant '" + who.tenant + "' has " +
                           std::to_string(ctx.limiter.max_queued()) + " jobs queued, its limit",
                       "", 10});
      if (const int wait = ctx.limiter.take_submission(who.tenant); wait > 0)
        return refuse({429, "rate_limited",
                       "tenant '" + who.tenant + "' is over " +
                           std::to_string(ctx.options.tenant_submissions_per_minute) +
                           " submissions per minute",
                       "", wait});
    }
  }
  if (req.has_header("Content-Encoding")) {
    return refuse({415, "unsupported_encoding",
                   "request bodies must not be compressed (Content-Encoding: " +
                       req.get_header_value("Content-Encoding") + ")",
                   ""});
  }
  if (req.method == "POST" || req.method == "PUT" || req.method == "PATCH") {
    if (!req.has_header("Content-Length")) {
      return refuse({411, "length_required",
                     "a request body needs Content-Length (chunked uploads are refused)", ""});
    }
    std::size_t length = 0;
    try {
      length = std::stoull(req.get_header_value("Content-Length"));
    } catch (const std::exception&) {
      length = max_body + 1;
    }
    if (length > max_body) {
      return refuse({413, "too_large",
                     "the body is " + std::to_string(length) + " bytes; the limit is " +
                         std::to_string(ctx.options.max_upload_mb) + " MiB",
                     "height"});
    }
    // Bodies being received at once are bounded: each reserves its length until its request
    // is over (answered, refused or cut off).
    const auto bytes = static_cast<std::int64_t>(length);
    const std::int64_t limit = std::int64_t{ctx.options.max_uploads_in_flight_mb} << 20;
    if (ctx.upload_bytes.fetch_add(bytes) + bytes > limit && bytes > 0) {
      ctx.upload_bytes.fetch_sub(bytes);
      return refuse({503, "busy",
                     "uploads of " + std::to_string(ctx.options.max_uploads_in_flight_mb) +
                         " MiB are being received already; retry shortly",
                     "", 2});
    }
    HttpFront::at_request_end([&ctx, bytes] { ctx.upload_bytes.fetch_sub(bytes); });
  }
  return R::Unhandled;
}

}  // namespace

void mount_api(httplib::Server& server, ApiContext& ctx) {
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

  server.Post("/v1/jobs",
              guarded(ctx, [&ctx](const auto& req, auto& res) { post_job(ctx, req, res); }));
  server.Post("/v1/plans",
              guarded(ctx, [&ctx](const auto& req, auto& res) { post_plan(ctx, req, res); }));
  server.Get("/v1/jobs",
             guarded(ctx, [&ctx](const auto& req, auto& res) { list_jobs(ctx, req, res); }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+))",
             guarded(ctx, [&ctx](const auto& req, auto& res) { get_job(ctx, req, res); }));
  server.Delete(R"(/v1/jobs/([0-9a-zA-Z_-]+))", guarded(ctx, [&ctx](const auto& req, auto& res) {
                  const Principal who = caller(ctx, req);
                  if (req.has_param("purge") && req.get_param_value("purge") == "true")
                    purge_job(ctx, req.matches[1], who, res);
                  else
                    cancel_job(ctx, req.matches[1], who, res);
                }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+)/events)",
             guarded(ctx, [&ctx](const auto& req, auto& res) {
               stream_events(ctx, req.matches[1], caller(ctx, req), res);
             }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+)/outputs/([0-9a-zA-Z_.-]+))",
             guarded(ctx, [&ctx](const auto& req, auto& res) { get_output(ctx, req, res); }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+)/previews/([0-9a-zA-Z_-]+)\.png)",
             guarded(ctx, [&ctx](const auto& req, auto& res) { get_map_preview(ctx, req, res); }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+)/height\.png)",
             guarded(ctx, [&ctx](const auto& req, auto& res) { get_height(ctx, req, res); }));
  server.Get(R"(/v1/jobs/([0-9a-zA-Z_-]+)/render\.png)",
             guarded(ctx, [&ctx](const auto& req, auto& res) { get_render(ctx, req, res); }));
  server.Get("/v1/spec-schema", guarded(ctx, [](const auto&, auto& res) {
               static const std::string schema = spec_schema().dump(1);
               res.set_content(schema, "application/schema+json");
             }));
  server.Get("/v1/devices",
             guarded(ctx, [&ctx](const auto&, auto& res) { list_devices(ctx, res); }));
  server.Get("/v1/openapi.json", guarded(ctx, [](const auto&, auto& res) {
               res.set_content(openapi_document(), "application/json");
             }));
  if (ctx.options.role != "worker") mount_web(server);
  server.Get("/livez",
             guarded(ctx, [](const auto&, auto& res) { res.set_content("ok\n", "text/plain"); }));
  server.Get("/readyz", guarded(ctx, [&ctx](const auto&, auto& res) {
               const std::string store_problem = ctx.store.health();
               const bool ready = ctx.scheduler.ready() && !ctx.draining && store_problem.empty();
               res.status = ready ? 200 : 503;
               res.set_content(ready                    ? "ready\n"
                               : ctx.draining           ? "draining\n"
                               : !store_problem.empty() ? "store failing: " + store_problem + "\n"
                                                        : "starting\n",
                               "text/plain");
             }));
  server.Get("/metrics", guarded(ctx, [&ctx](const auto&, auto& res) {
               res.set_content(ctx.metrics.render(ctx.store.counts()), "text/plain; version=0.0.4");
             }));
  server.set_error_handler([&ctx](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;  // a handler already answered
    if (res.status == 404 && !allowed_methods(req.path).empty() &&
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

JobBodyCache::Body JobBodyCache::find(const std::string& id, const std::string& etag) {
  std::lock_guard lock(mutex_);
  const auto it = bodies_.find(id);
  return it != bodies_.end() && it->second.first == etag ? it->second.second : nullptr;
}

void JobBodyCache::put(const std::string& id, const std::string& etag, Body body) {
  std::lock_guard lock(mutex_);
  if (bodies_.size() >= kCapacity && !bodies_.count(id)) bodies_.erase(bodies_.begin());
  bodies_[id] = {etag, std::move(body)};
}

void JobBodyCache::erase(const std::string& id) {
  std::lock_guard lock(mutex_);
  bodies_.erase(id);
}

}  // namespace hbake::service
