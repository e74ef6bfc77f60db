// GET /v1/jobs/{id}/events: a job's server-sent events, from the event hub and, for a job
// another daemon of the farm runs, from the store.
#include <httplib.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "service/api_errors.hpp"
#include "service/api_handlers.hpp"
#include "service/api_identity.hpp"

namespace hbake::service {
namespace {

using nlohmann::json;

// What one stream has sent so far (shared by the copies of its content provider).
struct StreamState {
  std::uint64_t seen = 0;
  bool sent_initial = false;
  bool done = false;
  JobState last_state = JobState::queued;  // the last state sent
  double last_fraction = -1;               // the highest progress sent
};

// One event, `event: NAME\ndata: JSON\n\n`; false when the peer is gone.
bool send_event(httplib::DataSink& sink, const char* event, const json& data) {
  const std::string msg = std::string("event: ") + event + "\ndata: " + data.dump() + "\n\n";
  return sink.write(msg.data(), msg.size());
}

// The stream's first chunk: the job's current state (and progress) from the store.
bool send_initial(ApiContext& ctx, const std::string& id, const JobRecord& first,
                  StreamState& state, httplib::DataSink& sink) {
  state.sent_initial = true;
  // Current state from the store; later events come from the hub: only those newer
  // than what the store already reflects.
  state.seen = ctx.hub.latest(id);
  const auto now = ctx.store.get(id).value_or(first);
  if (!send_event(sink, "state", {{"id", id}, {"state", state_name(now.state)}})) return false;
  state.last_state = now.state;
  if (is_final(now.state)) {
    sink.done();
    return true;
  }
  if (now.state == JobState::running && now.progress > 0) {
    state.last_fraction = now.progress;
    if (!send_event(sink, "progress", {{"fraction", now.progress}, {"stage", now.stage}}))
      return false;
  }
  return true;
}

// A second without events from the hub: what the store shows that was not sent yet, else
// `: keepalive`.
bool send_from_store(ApiContext& ctx, const std::string& id, StreamState& state,
                     httplib::DataSink& sink) {
  // The hub forgets a finished job after a while: the store has its final state (or
  // no record at all once the job is purged).
  const auto now = ctx.store.get(id);
  if (!now || is_final(now->state)) {
    state.done = true;
    if (now && !send_event(sink, "state", {{"id", id}, {"state", state_name(now->state)}}))
      return false;
    sink.done();
    return true;
  }
  // A job another daemon of the farm claimed or runs: its changes reach this daemon
  // only through the store, which its worker writes at most a second apart.
  bool sent = false;
  if (now->state != state.last_state) {
    state.last_state = now->state;
    if (!send_event(sink, "state", {{"id", id}, {"state", state_name(now->state)}})) return false;
    sent = true;
  }
  if (now->state == JobState::running && now->progress > state.last_fraction) {
    state.last_fraction = now->progress;
    if (!send_event(
            sink, "progress",
            {{"fraction", now->progress},
             {"stage", now->stage},
             {"eta_seconds", now->eta_seconds < 0 ? json(nullptr) : json(now->eta_seconds)}}))
      return false;
    sent = true;
  }
  if (sent) return true;
  const std::string keepalive = ": keepalive\n\n";
  return sink.write(keepalive.data(), keepalive.size());
}

// The hub's events for the job, in order, until its final state.
bool send_hub_events(const std::string& id, const std::deque<JobEvent>& events, StreamState& state,
                     httplib::DataSink& sink) {
  for (const auto& e : events) {
    state.seen = e.version;
    bool ok = true;
    if (e.state_change || is_final(e.state)) {
      // Not again when the store already showed this state (see below).
      if (e.state != state.last_state || is_final(e.state)) {
        state.last_state = e.state;
        ok = send_event(sink, "state", {{"id", id}, {"state", state_name(e.state)}});
      }
    } else {
      state.last_fraction = std::max(state.last_fraction, e.fraction);
      ok = send_event(sink, "progress",
                      {{"fraction", e.fraction},
                       {"stage", e.stage},
                       {"eta_seconds", e.eta_seconds < 0 ? json(nullptr) : json(e.eta_seconds)}});
    }
    if (!ok) return false;
    if (is_final(e.state)) {
      state.done = true;
      sink.done();
      return true;
    }
  }
  return true;
}

}  // namespace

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
  auto state = std::make_shared<StreamState>();
  res.set_header("Cache-Control", "no-store");
  res.set_header("X-Accel-Buffering", "no");  // nginx: pass each event on, do not buffer
  res.set_chunked_content_provider(
      "text/event-stream",
      [&ctx, id, state, first = job](std::size_t, httplib::DataSink& sink) {
        if (!state->sent_initial) return send_initial(ctx, id, first, *state, sink);
        if (state->done || ctx.hub.stopping()) {
          sink.done();
          return !ctx.hub.stopping();
        }
        const auto events = ctx.hub.wait(id, state->seen, std::chrono::milliseconds(1000));
        if (events.empty()) return send_from_store(ctx, id, *state, sink);
        return send_hub_events(id, events, *state, sink);
      },
      [&ctx](bool) { ctx.streams.fetch_sub(1); });
}

}  // namespace hbake::service
