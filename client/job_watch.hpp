// Following a job to its final state: the event stream first, polling when the stream cannot
// start or breaks, and the progress display both feed.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <optional>
#include <ostream>
#include <string>

#include "api_client.hpp"

namespace hbake::client {

// What a person sees of a running job.
struct JobView {
  std::string state;  // queued | running | succeeded | failed | canceled
  std::string stage;
  std::optional<double> fraction;     // 0..1, absent until the server reports progress
  std::optional<double> eta_seconds;  // absent (null) until measurable
};

bool is_final_state(const std::string& state);

// Lays the `state`/`progress` of a job JSON, a `state` event's data or a `progress` event's data
// over `view` (all three shapes are accepted: {"state"}, {"progress": {...}}, {"fraction", ...}).
void apply_update(JobView& view, const json& data);

// Draws progress on `out`: on a terminal one bar redrawn with '\r'; otherwise a plain line
// ("running horizon_integrate 42%") when the state or stage changes or a 10% step is crossed.
class ProgressReporter {
 public:
  ProgressReporter(std::ostream& out, bool tty) : out_(out), tty_(tty) {}
  ~ProgressReporter() { finish(); }
  ProgressReporter(const ProgressReporter&) = delete;
  ProgressReporter& operator=(const ProgressReporter&) = delete;

  void update(const JobView& view);
  void finish();  // ends the bar's line; further updates start a new one

 private:
  std::ostream& out_;
  bool tty_;
  bool bar_open_ = false;
  std::size_t bar_width_ = 0;
  std::string last_state_, last_stage_;
  int last_step_ = -1;
};

struct WaitOptions {
  std::chrono::milliseconds poll_interval{500};
  bool use_events = true;  // false: poll only
  // Set (by a signal handler, say): wait_for_job stops within about a second, the stream's
  // keepalive, and returns the job as last read, not final.
  const std::atomic<bool>* stop = nullptr;
};

// Follows job `id` until it is succeeded, failed or canceled and returns its final JSON (from
// GET /v1/jobs/{id}), or until options.stop is set. `on_update` sees every change. Throws
// ClientError when the job cannot be read (404, server gone).
json wait_for_job(ApiClient& api, const std::string& id, const WaitOptions& options,
                  const std::function<void(const JobView&)>& on_update);

}  // namespace hbake::client
