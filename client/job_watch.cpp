#include "job_watch.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <thread>

#include "sse_parser.hpp"

namespace hbake::client {

bool is_final_state(const std::string& state) {
  return state == "succeeded" || state == "failed" || state == "canceled";
}

namespace {

void apply_progress(JobView& view, const json& p) {
  if (!p.is_object()) return;
  if (p.contains("stage") && p["stage"].is_string()) view.stage = p["stage"];
  if (p.contains("fraction") && p["fraction"].is_number()) view.fraction = p["fraction"];
  if (p.contains("eta_seconds")) {
    if (p["eta_seconds"].is_number())
      view.eta_seconds = p["eta_seconds"].get<double>();
    else
      view.eta_seconds.reset();
  }
}

std::string format_seconds(double s) {
  char buf[32];
  if (s < 60)
    std::snprintf(buf, sizeof buf, "%.1f s", s);
  else
    std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s) / 60, static_cast<int>(s) % 60);
  return buf;
}

}  // namespace

void apply_update(JobView& view, const json& data) {
  if (!data.is_object()) return;
  if (data.contains("state") && data["state"].is_string()) view.state = data["state"];
  if (data.contains("progress")) apply_progress(view, data["progress"]);
  if (data.contains("fraction") || data.contains("stage")) apply_progress(view, data);
}

void ProgressReporter::update(const JobView& v) {
  const int percent =
      v.fraction ? static_cast<int>(std::floor(std::clamp(*v.fraction, 0.0, 1.0) * 100.0 + 1e-9))
                 : -1;
  if (tty_) {
    constexpr int kBar = 24;
    const int filled = percent < 0 ? 0 : percent * kBar / 100;
    std::string line = v.state.empty() ? "waiting" : v.state;
    line += " [" + std::string(static_cast<std::size_t>(filled), '#') +
            std::string(static_cast<std::size_t>(kBar - filled), '.') + "]";
    line += percent < 0 ? "    " : " " + std::to_string(percent) + "%";
    if (!v.stage.empty()) line += " " + v.stage;
    if (v.eta_seconds && !is_final_state(v.state))
      line += "  ETA " + format_seconds(*v.eta_seconds);
    // Pad over the previous, possibly longer, line.
    const std::size_t width = line.size();
    if (line.size() < bar_width_) line += std::string(bar_width_ - line.size(), ' ');
    bar_width_ = width;
    out_ << '\r' << line << std::flush;
    bar_open_ = true;
    return;
  }
  const int step = percent < 0 ? -1 : percent / 10;
  if (v.state == last_state_ &&
      (is_final_state(v.state) || (v.stage == last_stage_ && step == last_step_)))
    return;
  last_state_ = v.state;
  last_stage_ = v.stage;
  last_step_ = step;
  std::string line = v.state;
  // A finished job's last stage is history; show only the state.
  if (!is_final_state(v.state)) {
    if (!v.stage.empty()) line += " " + v.stage;
    if (percent >= 0) line += " " + std::to_string(percent) + "%";
    if (v.eta_seconds) line += " (ETA " + format_seconds(*v.eta_seconds) + ")";
  }
  out_ << line << '\n' << std::flush;
}

void ProgressReporter::finish() {
  if (!bar_open_) return;
  out_ << '\n' << std::flush;
  bar_open_ = false;
  bar_width_ = 0;
}

json wait_for_job(ApiClient& api, const std::string& id, const WaitOptions& options,
                  const std::function<void(const JobView&)>& on_update) {
  JobView view;
  auto stopped = [&] { return options.stop && options.stop->load(); };
  auto report = [&] {
    if (on_update) on_update(view);
  };
  json job = api.job(id);  // a 404 surfaces here, before any stream
  apply_update(view, job);
  report();
  if (is_final_state(view.state)) return job;

  if (options.use_events) {
    SseParser parser;
    try {
      api.stream_events(id, [&](const char* data, std::size_t size) {
        for (const SseEvent& e : parser.feed(data, size)) {
          if (e.name != "state" && e.name != "progress") continue;
          const json d = json::parse(e.data, nullptr, false);
          if (d.is_discarded()) continue;
          apply_update(view, d);
          if (e.name == "state" && d.is_string()) view.state = d;  // a bare "running"
          report();
        }
        return !is_final_state(view.state) && !stopped();
      });
    } catch (const ClientError& e) {
      // The stream is a convenience: a broken or refused one (503 too_many_streams) means
      // polling. A job that vanished does not.
      if (e.kind() == ErrorKind::http && e.status() == 404) throw;
    }
  }
  // Final state from events, or a stream that ended early: the job resource has the truth.
  for (;;) {
    job = api.job(id);
    apply_update(view, job);
    if (is_final_state(view.state)) break;
    report();
    if (stopped()) return job;
    std::this_thread::sleep_for(options.poll_interval);
  }
  report();
  return job;
}

}  // namespace hbake::client
