// Submissions: the multipart body POST /v1/jobs and POST /v1/plans share, the plan, and a new
// job checked, decoded, written and stored.
#include <httplib.h>

#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <string_view>

#include "bake/planner.hpp"
#include "bake/spec.hpp"
#include "common/height_field.hpp"
#include "common/sha256.hpp"
#include "io/height_reader.hpp"
#include "service/api_errors.hpp"
#include "service/api_handlers.hpp"
#include "service/api_identity.hpp"
#include "service/data_dir.hpp"
#include "service/job_view.hpp"

namespace hbake::service {
namespace {

using nlohmann::json;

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

// The multipart body POST /v1/jobs and POST /v1/plans share: parts 'spec' (JSON text, optional)
// and 'height' (the image, with a filename), the spec validated.
struct Submission {
  BakeSpec spec;
  std::string filename;  // the height part's, as valid UTF-8 ("height" when it has none)
  std::string_view content;
  // The optional 'albedo' part (scene.interreflection.albedo "map").
  std::string albedo_filename;
  std::optional<std::string_view> albedo;
  // The optional 'notify' part (POST /v1/jobs): the URL told when the job ends, unchecked here.
  std::string notify;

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
      throw ApiError{400, "malformed_request",
                     printable(std::string("spec is not JSON: ") + e.what()), "spec"};
    }
  }
  Submission sub{parse_spec(spec_json), "", {}, "", std::nullopt, {}};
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
  if (req.has_file("notify")) {
    sub.notify = req.get_file_value("notify").content;
    while (!sub.notify.empty() && (sub.notify.back() == '\n' || sub.notify.back() == '\r'))
      sub.notify.pop_back();
    if (sub.notify.empty())
      throw ApiError{422, "invalid_spec", "notify: the part is empty (leave it out for none)",
                     "notify"};
  }
  return sub;
}

// The albedo part decoded (one channel: RGB as Rec. 709 luminance), or nothing without one.
std::optional<HeightField> read_albedo(const ApiContext& ctx, const Submission& sub) {
  if (!sub.albedo) return std::nullopt;
  io::ReadOptions read;
  read.channel = "luminance";
  read.max_pixels = ctx.options.max_pixels;
  try {
    return io::read_height_memory(Submission::as_bytes_of(*sub.albedo), sub.albedo_filename, read);
  } catch (const Error& e) {  // name the part, not the height's field
    throw Error(e.code(), std::string("albedo: ") + e.what(), "albedo");
  }
}

// Whether a device of this daemon, or with a shared store of a live daemon of its farm (as its
// last heartbeat listed them), matches a spec's `device`: "any", an id, a kind or "host/id".
// With a shared store only devices count (a queue-only daemon of the farm has none to judge
// by: the farm's live workers decide).
bool can_run_in_farm(ApiContext& ctx, const std::string& constraint) {
  if (!ctx.store.shared()) return ctx.scheduler.can_run(constraint);
  if (ctx.scheduler.has_device(constraint)) return true;
  const auto lease = ctx.options.lease.lease;
  for (const auto& w : ctx.store.workers(lease)) {
    if (!w.info.contains("devices") || !w.info["devices"].is_array()) continue;
    for (const auto& d : w.info["devices"]) {
      if (!d.is_object() || d.value("quarantined", false)) continue;
      const std::string id = d.value("id", "");
      if (constraint == id || constraint == d.value("kind", "") ||
          constraint == qualified_device(w.id, id))
        return true;
    }
  }
  return false;
}

// The farm's devices as a refusal lists them: "pocl:0 (cpu, host/1234)", this daemon's first,
// then (shared store) the live workers'; quarantined ones say so.
std::string farm_devices(ApiContext& ctx) {
  const std::string me = local_worker_id();
  std::string list;
  auto add = [&list](const std::string& id, const std::string& kind, const std::string& worker,
                     bool quarantined) {
    list += (list.empty() ? "" : ", ") + id + " (" + kind + ", " + worker +
            (quarantined ? ", quarantined" : "") + ")";
  };
  for (const auto& d : ctx.scheduler.devices()) add(d.id, d.kind, me, d.quarantined);
  if (ctx.store.shared())
    for (const auto& w : ctx.store.workers(ctx.options.lease.lease)) {
      if (w.id == me || !w.info.contains("devices") || !w.info["devices"].is_array()) continue;
      for (const auto& d : w.info["devices"])
        if (d.is_object())
          add(d.value("id", std::string()), d.value("kind", std::string()), w.id,
              d.value("quarantined", false));
    }
  return list.empty() ? std::string("none") : list;
}

// A constraint any device of a kind meets, one a worker that joins later may have: "any" or a
// kind (not an id, which names one machine's device).
bool names_a_kind(const std::string& constraint) {
  return constraint == "any" || constraint == "cpu" || constraint == "gpu" ||
         constraint == "accelerator";
}

// A job's `device` checked against the farm: "" when a device can run it now; with a shared
// store, a warning when only its kind is named and no live worker has one (the job waits for
// one to join); otherwise 503 no_device listing the farm's devices.
std::string check_device(ApiContext& ctx, const std::string& constraint) {
  if (can_run_in_farm(ctx, constraint)) return "";
  if (ctx.store.shared() && names_a_kind(constraint))
    return "no live worker has " +
           (constraint == "any" ? std::string("a device") : "a " + constraint) +
           " now: the job waits in the queue until one joins the farm";
  const std::string quarantine = ctx.scheduler.not_ready_reason();
  throw ApiError{503, "no_device",
                 "no device here" + std::string(ctx.store.shared() ? " or in the farm" : "") +
                     " can run device '" + constraint + "'" +
                     (quarantine.empty() ? "" : " (" + quarantine + ")") +
                     "; the farm's devices: " + farm_devices(ctx),
                 "device"};
}

// The inputs as a job's record lists them: the height part's filename, size and SHA-256, and the
// albedo part's when there is one.
json input_record(const Submission& sub, std::span<const std::byte> bytes) {
  const std::string input_sha = sha256_hex(bytes);
  json input = {{"filename", sub.filename}, {"bytes", sub.content.size()}, {"sha256", input_sha}};
  if (sub.albedo)
    input["albedo"] = {{"filename", sub.albedo_filename},
                       {"bytes", sub.albedo->size()},
                       {"sha256", sha256_hex(Submission::as_bytes_of(*sub.albedo))}};
  return input;
}

// A new job's record, not yet stored: a fresh id, the normalised spec, the caller's tenant, the
// Idempotency-Key and the hash that tells a replay of this request from another one.
JobRecord new_job_record(const httplib::Request& req, const BakeSpec& spec, const Principal& who,
                         const json& normalised, const json& input) {
  JobRecord job;
  job.id = new_job_id();
  job.priority = spec.priority;
  job.created_at = utc_now();
  job.spec = spec;
  job.device_constraint = spec.device;
  job.tenant = who.tenant;
  job.idempotency_key = req.get_header_value("Idempotency-Key");
  if (job.idempotency_key.size() > 255)
    throw ApiError{422, "invalid_argument", "Idempotency-Key is over 255 bytes", "Idempotency-Key"};
  job.request_hash = request_hash(normalised, inputs_digest(input));
  return job;
}

// Same key, same request: the first job. Same key, another request: refused.
void answer_existing(const JobRecord& existing, const std::string& idempotency_key,
                     const json& normalised, const json& input, httplib::Response& res) {
  if (!same_request(existing.request_hash, normalised, inputs_digest(input)))
    throw ApiError{422, "idempotency_mismatch",
                   "Idempotency-Key '" + idempotency_key +
                       "' was used for a different request (job " + existing.id + ")",
                   "Idempotency-Key"};
  res.set_header("Location", "/v1/jobs/" + existing.id);
  send_json(res, 200, to_api_json(existing));
}

// 429 when the queue, or the tenant's share of it, is full.
void check_queue_limits(ApiContext& ctx, const std::string& tenant) {
  if (ctx.store.count(JobState::queued, std::nullopt) >= ctx.options.max_queue)
    throw ApiError{429, "queue_full",
                   "the queue holds " + std::to_string(ctx.options.max_queue) + " jobs", "", 5};
  if (ctx.limiter.max_queued() > 0 &&
      ctx.store.count(JobState::queued, tenant) >= ctx.limiter.max_queued())
    throw ApiError{429, "tenant_queue_full",
                   "tenant '" + tenant + "' has " + std::to_string(ctx.limiter.max_queued()) +
                       " jobs queued, its limit",
                   "", 10};
}

// The folder (job.json and the input) is durable before the record is: a crash in between
// leaves an orphan folder, never a job without its input. A failed write or insert (a full
// disk: 507) leaves no folder. Returns the stored record: this job's, or the job another request
// with the same Idempotency-Key stored first.
JobRecord store_job(ApiContext& ctx, const JobRecord& job, const Submission& sub,
                    std::span<const std::byte> bytes) {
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
  return std::move(*inserted);
}

}  // namespace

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

void post_job(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const Principal who = caller(ctx, req);
  if (ctx.draining)
    throw ApiError{503, "draining", "the daemon is shutting down; retry elsewhere or later", "", 5};
  ctx.disk.restore_if_room();  // a reserve released on a full disk comes back before new work
  const Submission sub = read_submission(req, "POST /v1/jobs");
  const BakeSpec& spec = sub.spec;
  const std::string device_warning = check_device(ctx, spec.device);

  // Everything that can refuse the request without its pixels comes first: an idempotent
  // replay or a full queue never pays for a decode.
  const std::string& filename = sub.filename;
  const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(sub.content.data()),
                                         sub.content.size());
  const json input = input_record(sub, bytes);
  const json normalised = spec.to_json();
  JobRecord job = new_job_record(req, spec, who, normalised, input);
  if (!sub.notify.empty()) {
    checked_notify_url(ctx.options.notify, sub.notify);  // Error(invalid_spec, "notify") if not
    job.notify = sub.notify;
  }
  if (!job.idempotency_key.empty())
    if (auto existing = ctx.store.find_by_idempotency_key(job.idempotency_key, job.tenant)) {
      answer_existing(*existing, job.idempotency_key, normalised, input, res);
      return;
    }
  check_queue_limits(ctx, job.tenant);

  io::ReadOptions read;
  read.channel = spec.channel;
  read.max_pixels = ctx.options.max_pixels;
  // A map no device here can hold is refused from its header (413), before its pixels decode.
  read.check_size = [&ctx, &spec](int width, int height) {
    ctx.scheduler.check_fits(spec, plan_bake(spec), width, height);
  };
  // Decoded in full now, so a bad image is refused at submission, never half-way in a worker.
  io::HeightInfo info;
  const HeightField field = io::read_height_memory(bytes, filename, read, &info);
  const std::optional<HeightField> albedo = read_albedo(ctx, sub);
  job.input = input;
  job.input["width"] = field.width;
  job.input["height"] = field.height;
  job.input["channel"] = info.channel;
  job.warnings = info.warnings;
  if (!device_warning.empty()) job.warnings.push_back(device_warning);
  job.plan = plan_job(field, spec, albedo ? &*albedo : nullptr);  // check_albedo refuses here

  const JobRecord stored = store_job(ctx, job, sub, bytes);
  if (stored.id != job.id) {  // the same key arrived twice at once: the other one won
    remove_job_folder(ctx.options.data_dir, job.id);
    answer_existing(stored, job.idempotency_key, normalised, input, res);
    return;
  }
  ctx.hub.publish(stored.id, JobState::queued, 0.0, "", -1);
  ctx.log.accepted(stored.id, sub.filename, static_cast<std::int64_t>(sub.content.size()),
                   normalised.value("outputs", json::array()));
  ctx.scheduler.notify();
  res.set_header("Location", "/v1/jobs/" + stored.id);
  send_json(res, 202, to_api_json(stored));
}

}  // namespace hbake::service
