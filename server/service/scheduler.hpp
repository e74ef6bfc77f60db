// One worker thread per OpenCL device, all serving the one durable queue (heterogeneous: a CPU
// and a GPU take jobs at the same time; a job's `device` constraint is honoured by claim_next).
// A worker claims a job, runs the bake pipeline (bake/pipeline.hpp) with progress pushed to the
// event hub (and persisted at a coarse interval), and records the final state under its claim's
// attempt; a refused attempt (the job was re-queued meanwhile) is dropped, recording nothing.
// Nothing escapes a worker: every error becomes the job's error. A job that ends in any state but
// succeeded lists no outputs, and whatever files its bake wrote are removed.
//
// A device that fails (an OpenCL error mid-bake): the attempt ends with the call and status;
// where another device can take the job (another ready device here, or the farm's workers on a
// shared store) and the job has attempts left, it goes back to the queue, and the failing worker
// waits before it claims again so that a healthy device takes it first; otherwise the job fails
// with that error. A device that fails kQuarantineAfter attempts in a row is quarantined: it
// claims nothing more until the daemon restarts, and says why (/v1/devices, /metrics).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "bake/engine.hpp"
#include "service/device_status.hpp"
#include "service/event_hub.hpp"
#include "service/event_log.hpp"
#include "service/metrics.hpp"
#include "service/notifier.hpp"
#include "service/store_names.hpp"

namespace hbake::service {

// This daemon as a worker of the store it shares: "host/pid". A claim's owner is
// "host/pid/device" (worker_of gives the worker back).
std::string local_worker_id();

class Scheduler {
 public:
  // `log` hears each attempt start and end (event_log.hpp).
  // `max_attempts`: the claims a job gets (a device error re-queues a job only below it).
  Scheduler(JobStore& store, EventHub& hub, Metrics& metrics, EventLog& log,
            std::filesystem::path data_dir, std::int64_t max_pixels, int max_attempts);
  // Each attempt bakes into its own folder (attempt_out_dir); only an attempt the store accepted
  // as the job's end moves its maps to DATA/jobs/<id>/out, so a worker that lost its claim (a
  // lease that expired while it was stopped) never writes over the maps of the one that holds it.
  ~Scheduler();

  // Opens the devices ({"all"}, or device selectors: ids or kinds) and starts one worker each;
  // each worker builds its kernels with a tiny warm-up bake before it takes jobs (readiness).
  // Throws Error(no_device) when that leaves no device. {"none"}: no worker here, every device
  // constraint accepted: a queue-only daemon whose jobs run wherever workers share its store.
  void start(const std::vector<std::string>& devices);
  // Jobs this scheduler ends tell their notify URL through `n` (set before start; null: none).
  void set_notifier(Notifier* n) { notifier_ = n; }
  void notify();  // a job was queued
  // Sets the cancel token of a running job; false if no worker runs it.
  bool cancel_running(const std::string& id);
  // Stops claiming; waits up to `grace` for running jobs, then cancels and re-queues the rest.
  void drain(std::chrono::milliseconds grace);

  // Whether a worker of this daemon runs job `id` now.
  bool runs(const std::string& id) const;
  // Every device that is not quarantined is ready, and one at least is not quarantined.
  bool ready() const;
  // Why not ready(), for /readyz: "" when ready or still starting.
  std::string not_ready_reason() const;
  bool can_run(const std::string& constraint) const;
  // Whether a device of this daemon that is not quarantined takes `constraint` (queue only:
  // none does).
  bool has_device(const std::string& constraint) const;
  // Throws Error(image_too_large) when no device of this daemon that can run `spec.device` can
  // hold a width x height bake of `spec` as `plan` runs it (Engine::check_fits: the first such
  // device's reason). With nothing to judge by (queue only, or a shared store: the farm may have
  // a larger device) it returns.
  void check_fits(const BakeSpec& spec, const Plan& plan, int width, int height) const;
  std::vector<DeviceStatus> devices() const;

 private:
  struct Worker;
  static bool takes(const Worker& w, const std::string& constraint);
  void run_worker(Worker& w);
  void run_job(Worker& w, JobRecord job);
  // After an attempt that ended with a device error on `w`: counts it (quarantining `w` at
  // kQuarantineAfter in a row) and says whether the job goes back to the queue for another device.
  bool count_device_failure(Worker& w, const JobRecord& job, const std::string& message);
  // Whether a device other than `w` can take a job with `constraint` (a ready, unquarantined one
  // here; the farm's, on a shared store). Caller holds mutex_.
  bool another_device_for(const Worker& w, const std::string& constraint) const;

  JobStore& store_;
  EventHub& hub_;
  Metrics& metrics_;
  EventLog& log_;
  std::filesystem::path data_dir_;
  std::int64_t max_pixels_;
  int max_attempts_;
  Notifier* notifier_ = nullptr;
  std::vector<std::unique_ptr<Worker>> workers_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::atomic<bool> stopping_{false};
  std::atomic<bool> requeue_on_cancel_{false};
  bool queue_only_ = false;
};

}  // namespace hbake::service
