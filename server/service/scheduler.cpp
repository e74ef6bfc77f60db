#include "service/scheduler.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <climits>
#include <cstdio>
#include <functional>
#include <thread>

#include "bake/pipeline.hpp"
#include "bake/spec.hpp"
#include "cl/devices.hpp"
#include "common/durable_file.hpp"
#include "common/error.hpp"
#include "service/data_dir.hpp"

namespace hbake::service {

using Clock = std::chrono::steady_clock;

namespace {

// "host/pid/device": who holds a claim, unique among the workers sharing a store.
std::string worker_identity(const std::string& device_id) {
  return local_worker_id() + "/" + device_id;
}

}  // namespace

std::string local_worker_id() {
  char host[HOST_NAME_MAX + 1] = {};
  if (::gethostname(host, sizeof host - 1) != 0) std::snprintf(host, sizeof host, "unknown-host");
  return std::string(host) + "/" + std::to_string(::getpid());
}

struct Scheduler::Worker {
  std::unique_ptr<Engine> engine;
  DeviceStatus status;
  std::string owner;                    // worker_identity()
  std::shared_ptr<CancelToken> cancel;  // of the running job
  std::thread thread;
  Clock::time_point claim_after;  // after a device error: no claim before this
};

// Whether a job's `device` constraint lets worker `w` take it: "any", its id, its kind, or its
// farm-wide "host/id".
bool Scheduler::takes(const Worker& w, const std::string& constraint) {
  return constraint == "any" || constraint == w.status.id || constraint == w.status.kind ||
         constraint == qualified_device(w.owner, w.status.id);
}

Scheduler::Scheduler(JobStore& store, EventHub& hub, Metrics& metrics, EventLog& log,
                     std::filesystem::path data_dir, std::int64_t max_pixels, int max_attempts)
    : store_(store),
      hub_(hub),
      metrics_(metrics),
      log_(log),
      data_dir_(std::move(data_dir)),
      max_pixels_(max_pixels),
      max_attempts_(max_attempts) {}

Scheduler::~Scheduler() {
  drain(std::chrono::milliseconds(0));
}

void Scheduler::start(const std::vector<std::string>& devices) {
  if (devices.empty()) throw Error(ErrorCode::no_device, "no device selected (--devices is empty)");
  if (devices.size() == 1 && devices[0] == "none") {
    queue_only_ = true;  // takes submissions; workers elsewhere (or a later daemon) run them
    return;
  }
  std::vector<std::string> selectors;
  if (devices.size() == 1 && devices[0] == "all") {
    for (const auto& d : cl::list_devices()) selectors.push_back(d.id);
  } else {
    selectors = devices;
  }
  if (selectors.empty()) throw Error(ErrorCode::no_device, "no OpenCL device found");
  for (const auto& sel : selectors) {
    auto w = std::make_unique<Worker>();
    w->engine = std::make_unique<Engine>(sel);
    const auto& info = w->engine->device_info();
    w->status.id = info.id;
    w->status.name = info.name;
    w->status.kind = info.kind;
    w->owner = worker_identity(info.id);
    workers_.push_back(std::move(w));
  }
  for (auto& w : workers_) w->thread = std::thread([this, raw = w.get()] { run_worker(*raw); });
}

void Scheduler::notify() {
  wake_.notify_all();
}

bool Scheduler::cancel_running(const std::string& id) {
  std::lock_guard lock(mutex_);
  for (auto& w : workers_)
    if (w->status.job == id && w->cancel) {
      w->cancel->cancel();
      return true;
    }
  return false;
}

void Scheduler::drain(std::chrono::milliseconds grace) {
  if (stopping_.exchange(true)) return;
  wake_.notify_all();
  const auto deadline = Clock::now() + grace;
  auto busy = [&] {
    std::lock_guard lock(mutex_);
    for (auto& w : workers_)
      if (!w->status.job.empty()) return true;
    return false;
  };
  while (busy() && Clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  {
    // Past the grace period: stop what still runs; the worker puts it back in the queue.
    std::lock_guard lock(mutex_);
    requeue_on_cancel_ = true;
    for (auto& w : workers_)
      if (w->cancel) w->cancel->cancel();
  }
  for (auto& w : workers_)
    if (w->thread.joinable()) w->thread.join();
}

bool Scheduler::runs(const std::string& id) const {
  std::lock_guard lock(mutex_);
  for (const auto& w : workers_)
    if (w->status.job == id) return true;
  return false;
}

bool Scheduler::ready() const {
  std::lock_guard lock(mutex_);
  if (queue_only_) return !stopping_;
  if (workers_.empty() || stopping_) return false;
  bool usable = false;
  for (const auto& w : workers_) {
    if (w->status.quarantined) continue;
    if (!w->status.ready) return false;
    usable = true;
  }
  return usable;
}

std::string Scheduler::not_ready_reason() const {
  std::lock_guard lock(mutex_);
  if (queue_only_ || workers_.empty()) return "";
  std::string why;
  for (const auto& w : workers_) {
    if (!w->status.quarantined) return "";
    why += (why.empty() ? "" : "; ") + w->status.id + ": " + w->status.last_error;
  }
  return "every device is quarantined after " + std::to_string(kQuarantineAfter) +
         " failures in a row (" + why + ")";
}

bool Scheduler::can_run(const std::string& constraint) const {
  std::lock_guard lock(mutex_);
  if (queue_only_) return true;  // no device here to judge by
  for (const auto& w : workers_)
    if (!w->status.quarantined && takes(*w, constraint)) return true;
  return false;
}

bool Scheduler::has_device(const std::string& constraint) const {
  std::lock_guard lock(mutex_);
  for (const auto& w : workers_)
    if (!w->status.quarantined && takes(*w, constraint)) return true;
  return false;
}

void Scheduler::check_fits(const BakeSpec& spec, const Plan& plan, int width, int height) const {
  std::lock_guard lock(mutex_);
  if (queue_only_ || store_.shared()) return;
  std::optional<Error> first;
  for (const auto& w : workers_) {
    if (w->status.quarantined || !takes(*w, spec.device)) continue;
    try {
      w->engine->check_fits(spec, plan, width, height);
      return;
    } catch (const Error& e) {
      if (!first) first = e;
    }
  }
  if (first) throw *first;
}

bool Scheduler::another_device_for(const Worker& self, const std::string& constraint) const {
  if (store_.shared()) return true;  // the farm's workers claim from the same queue
  for (const auto& w : workers_)
    if (w.get() != &self && w->status.ready && !w->status.quarantined && takes(*w, constraint))
      return true;
  return false;
}

bool Scheduler::count_device_failure(Worker& w, const JobRecord& job, const std::string& message) {
  std::lock_guard lock(mutex_);
  DeviceStatus& s = w.status;
  s.failed++;
  s.last_error = message;
  if (++s.failures >= kQuarantineAfter && !s.quarantined) {
    s.quarantined = true;
    log_.quarantined(s.id, s.failures, message);
  }
  w.claim_after = Clock::now() + std::chrono::seconds(2 * s.failures);
  return job.attempts < max_attempts_ && another_device_for(w, job.spec.device);
}

std::vector<DeviceStatus> Scheduler::devices() const {
  std::lock_guard lock(mutex_);
  std::vector<DeviceStatus> out;
  for (const auto& w : workers_) out.push_back(w->status);
  return out;
}

void Scheduler::run_worker(Worker& w) {
  try {
    // Warm-up: builds (or loads from the binary cache) the default spec's kernels.
    HeightField tiny{8, 8, std::vector<float>(64, 0.0f)};
    for (int i = 0; i < 64; ++i) tiny.values[i] = static_cast<float>((i * 37) % 11) / 11.0f;
    w.engine->bake(tiny, parse_spec(nlohmann::json::object()));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hbaked: device %s failed its warm-up: %s\n", w.status.id.c_str(),
                 e.what());
    return;  // never ready: /readyz stays false
  }
  {
    std::lock_guard lock(mutex_);
    w.status.ready = true;
  }
  while (!stopping_) {
    {
      // Quarantined: nothing more. After a failure: wait before claiming (longer the more in a
      // row), so that a healthy device takes the job this one gave back.
      std::unique_lock lock(mutex_);
      if (w.status.quarantined || Clock::now() < w.claim_after) {
        wake_.wait_until(lock, w.status.quarantined ? Clock::now() + std::chrono::milliseconds(500)
                                                    : w.claim_after);
        continue;
      }
    }
    std::optional<JobRecord> job;
    try {
      job = store_.claim_next(w.owner, w.status.id, w.status.kind);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "hbaked: job store: %s\n", e.what());
    }
    if (!job) {
      std::unique_lock lock(mutex_);
      wake_.wait_for(lock, std::chrono::milliseconds(500));
      continue;
    }
    run_job(w, std::move(*job));
  }
}

namespace {

// How one attempt's bake ended, as the store is to record it.
struct AttemptEnd {
  JobState state = JobState::failed;
  nlohmann::json stages = nlohmann::json::array(), outputs = nlohmann::json::array(), error;
  std::vector<StageTime> stage_times;
  double seconds = 0;     // the attempt's wall time
  bool requeued = false;  // canceled by a drain: back to the queue, not canceled
};

// The attempt's progress: published to the hub, and written to the store at most once a second.
// A store that refuses the attempt sets `lost` (the job was re-queued, perhaps claimed again,
// behind our back) and cancels the bake, as does a cancel asked of another daemon of the farm.
ProgressCallback attempt_progress(JobStore& store, EventHub& hub, const std::string& id,
                                  int attempt, CancelToken& token, bool& lost) {
  const auto t0 = Clock::now();
  return [&store, &hub, &token, &lost, id, attempt, t0,
          last_persist = t0](const BakeProgress& p) mutable {
    if (lost) return;
    const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
    // The engine's estimate (cost model, rescaled by the measured rate); failing that, the
    // rate so far once there is enough progress to measure one.
    const double eta = p.eta_seconds >= 0.0 ? p.eta_seconds
                       : p.fraction > 0.06 && p.fraction < 1.0
                           ? elapsed * (1.0 - p.fraction) / p.fraction
                           : -1.0;
    if (Clock::now() - last_persist > std::chrono::seconds(1)) {
      last_persist = Clock::now();
      try {
        const ProgressAck ack = store.update_progress(id, attempt, p.fraction, p.stage, eta);
        if (!ack) {
          lost = true;
          token.cancel();
          return;
        }
        if (ack.cancel_requested) token.cancel();
      } catch (const std::exception&) {
        // Progress is advisory; the final state is what must be durable.
      }
    }
    hub.publish(id, JobState::running, p.fraction, p.stage, eta);
  };
}

// The attempt's bake through the pipeline (its request read from the job's folder), and how it
// ended: any error, reading the request included, is the attempt's end. A cancel is a re-queue
// when `requeue_on_cancel` is set by then (a drain past its grace period sets it, then cancels).
AttemptEnd bake_attempt(Engine& engine, const std::function<PipelineRequest()>& request,
                        const ProgressCallback& progress, const CancelToken& token,
                        const std::atomic<bool>& requeue_on_cancel) {
  AttemptEnd end;
  try {
    PipelineResult result = run_pipeline(engine, request(), progress, &token);
    end.stages = result.manifest["stages"];
    end.outputs = result.manifest["outputs"];
    end.stage_times = std::move(result.stages);
    end.state = JobState::succeeded;
  } catch (const Error& e) {
    if (e.code() == ErrorCode::canceled && requeue_on_cancel) {
      end.requeued = true;
    } else if (e.code() == ErrorCode::canceled) {
      end.state = JobState::canceled;
    } else {
      end.error = {{"code", error_code_name(e.code())}, {"message", printable(e.what())}};
      if (!e.field().empty()) end.error["field"] = e.field();
    }
  } catch (const std::exception& e) {
    end.error = {{"code", "internal"}, {"message", printable(e.what())}};
  }
  return end;
}

// How long the recorder waits between tries of an end the store could not take: doubling from
// the first to the last.
constexpr auto kRecordRetryFirst = std::chrono::milliseconds(100);
constexpr auto kRecordRetryLast = std::chrono::seconds(2);

enum class Recorded { landed, refused, abandoned };

// Records how an attempt ended (finish, or requeue after a drain), publishes its maps and its
// events, and removes what the attempt left unpublished; a refused attempt records nothing. An
// end the store cannot take now (the database is away) is tried again until it lands, the store
// refuses it, or the daemon stops: the worker stays busy with it meanwhile, and its heartbeat
// keeps the claim, so no job is left running with nobody to finish it.
struct AttemptRecorder {
  JobStore& store;
  EventHub& hub;
  Metrics& metrics;
  EventLog& log;
  const std::filesystem::path& data_dir;
  const std::atomic<bool>& stopping;
  Notifier* notifier;  // null: no webhooks
  void operator()(const std::string& owner, const std::string& id, int attempt,
                  const AttemptEnd& end, bool lost) const;

 private:
  Recorded record(const std::string& id, int attempt, const AttemptEnd& end) const;
  void published(const std::string& id, int attempt, const AttemptEnd& end) const;
};

Recorded AttemptRecorder::record(const std::string& id, int attempt, const AttemptEnd& end) const {
  const JobState target = end.requeued ? JobState::queued : end.state;
  auto delay = std::chrono::duration_cast<std::chrono::milliseconds>(kRecordRetryFirst);
  for (int tries = 0;; ++tries) {
    try {
      const bool took =
          end.requeued ? store.requeue(id, attempt)
                       : store.finish(id, attempt, end.state, end.stages, end.outputs, end.error);
      if (took) return Recorded::landed;
      if (tries == 0) return Recorded::refused;
      // Refused on a retry: an earlier try may have landed and only its answer been lost.
      const std::optional<JobRecord> now = store.get(id);
      return now && now->attempts == attempt && now->state == target ? Recorded::landed
                                                                     : Recorded::refused;
    } catch (const std::exception& e) {
      if (tries % 30 == 0)
        std::fprintf(stderr, "hbaked: cannot record the end of job %s attempt %d yet: %s\n",
                     id.c_str(), attempt, e.what());
    }
    if (stopping) return Recorded::abandoned;
    std::this_thread::sleep_for(delay);
    delay = std::min<std::chrono::milliseconds>(delay * 2, kRecordRetryLast);
  }
}

void AttemptRecorder::published(const std::string& id, int attempt, const AttemptEnd& end) const {
  if (end.requeued) {
    hub.publish(id, JobState::queued, 0.0, "", -1);
    return;
  }
  for (const auto& s : end.stage_times) metrics.observe_stage(s.stage, s.seconds);
  metrics.count_job_finished(end.state);
  // The job's maps now: this attempt's. Partial maps of a failed or canceled bake (a full disk
  // midway) are not outputs.
  if (end.state == JobState::succeeded) publish_attempt_outputs(data_dir, id, attempt);
  hub.publish(id, end.state, end.state == JobState::succeeded ? 1.0 : 0.0, "", -1);
  if (end.state == JobState::succeeded)
    log.finished(id, end.seconds, end.stages);
  else if (end.state == JobState::canceled)
    log.canceled(id);
  else
    log.failed(id, end.error.is_object() ? end.error.value("code", "internal") : "internal",
               end.error.is_object() ? end.error.value("message", "") : "");
  if (notifier) tell_job_ended(*notifier, store, id);
}

void AttemptRecorder::operator()(const std::string& owner, const std::string& id, int attempt,
                                 const AttemptEnd& end, bool lost) const {
  try {
    const Recorded r = lost ? Recorded::refused : record(id, attempt, end);
    if (r == Recorded::landed) published(id, attempt, end);
    // Whatever this attempt wrote and did not publish (lost, re-queued, failed) goes.
    remove_all_durably(attempt_out_dir(data_dir, id, attempt));
    if (r == Recorded::refused)
      std::fprintf(stderr,
                   "hbaked: job %s attempt %d no longer belongs to %s; its result is dropped\n",
                   id.c_str(), attempt, owner.c_str());
    if (r == Recorded::abandoned)
      std::fprintf(stderr,
                   "hbaked: the end of job %s attempt %d was not recorded before this daemon "
                   "stopped; the job runs again once its lease runs out\n",
                   id.c_str(), attempt);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hbaked: cannot record the end of job %s: %s\n", id.c_str(), e.what());
  }
}

}  // namespace

void Scheduler::run_job(Worker& w, JobRecord job) {
  auto token = std::make_shared<CancelToken>();
  {
    std::lock_guard lock(mutex_);
    w.status.job = job.id;
    w.cancel = token;
  }
  const int attempt = job.attempts;
  try {
    remove_superseded_attempts(data_dir_, job.id, attempt);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hbaked: job %s: %s\n", job.id.c_str(), e.what());
  }
  bool lost = false;  // set once the store refuses this attempt: nothing of it is recorded
  hub_.publish(job.id, JobState::running, 0.0, "", -1);
  log_.started(job.id, w.status.id, attempt);
  const auto t0 = Clock::now();
  AttemptEnd end = bake_attempt(
      *w.engine, [&] { return job_pipeline_request(data_dir_, job, max_pixels_, attempt); },
      attempt_progress(store_, hub_, job.id, attempt, *token, lost), *token, requeue_on_cancel_);
  end.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  metrics_.add_device_busy(w.status.id, end.seconds);
  if (!end.requeued && end.state == JobState::failed && end.error.is_object() &&
      end.error.value("code", "") == "device") {
    const std::string message = end.error.value("message", "");
    if (count_device_failure(w, job, message)) {
      end.requeued = true;  // for another device; this attempt's error goes to the log
      log_.requeued(job.id, w.status.id, message);
    }
  } else if (end.state == JobState::succeeded) {
    std::lock_guard lock(mutex_);
    w.status.failures = 0;
  }
  AttemptRecorder{store_, hub_, metrics_, log_, data_dir_, stopping_, notifier_}(
      w.owner, job.id, attempt, end, lost);
  std::lock_guard lock(mutex_);
  w.status.job.clear();
  w.cancel.reset();
}

}  // namespace hbake::service
