#include "service/event_log.hpp"

#include <cstdint>
#include <cstdio>

#include "common/error.hpp"
#include "service/store_names.hpp"

namespace hbake::service {
namespace {

using nlohmann::json;

std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", s);
  return buf;
}

std::string joined(const json& list) {
  std::string out;
  if (!list.is_array()) return out;
  for (const auto& v : list) {
    if (!out.empty()) out += ",";
    out += v.is_string() ? v.get<std::string>() : v.dump();
  }
  return out;
}

}  // namespace

const char* log_level_name(LogLevel level) {
  switch (level) {
    case LogLevel::error:
      return "error";
    case LogLevel::warn:
      return "warn";
    case LogLevel::info:
      return "info";
  }
  return "info";
}

void EventLog::write(LogLevel level, std::string_view event, const std::string& job,
                     const json& fields, const std::string& text) {
  if (static_cast<int>(level) > static_cast<int>(level_)) return;
  std::string line;
  if (format_ == LogFormat::json) {
    json j = {{"time", utc_now()}, {"level", log_level_name(level)}, {"event", std::string(event)}};
    if (!job.empty()) j["job"] = job;
    if (fields.is_object())
      for (const auto& [key, value] : fields.items()) j[key] = value;
    line = j.dump(-1, ' ', true, json::error_handler_t::replace);  // ASCII: \uXXXX escapes
  } else {
    line = "hbaked: " + std::string(level == LogLevel::info ? "" : log_level_name(level)) +
           (level == LogLevel::info ? "" : ": ") + printable(text);
  }
  line += '\n';
  std::lock_guard lock(mutex_);
  std::fwrite(line.data(), 1, line.size(), out_);
  std::fflush(out_);
}

void EventLog::device(const std::string& id, const std::string& name, const std::string& kind) {
  write(LogLevel::info, "device", "", {{"device", id}, {"name", name}, {"kind", kind}},
        "device " + id + ": " + name + " (" + kind + ")");
}

void EventLog::accepted(const std::string& job, const std::string& filename, std::int64_t bytes,
                        const json& outputs) {
  write(LogLevel::info, "accepted", job,
        {{"filename", printable(filename)}, {"bytes", bytes}, {"outputs", outputs}},
        "job " + job + " accepted: " + filename + ", " + std::to_string(bytes) +
            " bytes, outputs " + joined(outputs));
}

void EventLog::started(const std::string& job, const std::string& device, int attempt) {
  write(LogLevel::info, "started", job, {{"device", device}, {"attempt", attempt}},
        "job " + job + " started on " + device + " (attempt " + std::to_string(attempt) + ")");
}

void EventLog::finished(const std::string& job, double seconds, const json& stages) {
  std::string times;
  if (stages.is_array())
    for (const auto& s : stages)
      if (s.is_object()) {
        times += times.empty() ? " (" : ", ";
        times += s.value("name", "?") + " " + seconds_text(s.value("seconds", 0.0)) + " s";
      }
  if (!times.empty()) times += ")";
  write(LogLevel::info, "finished", job, {{"seconds", seconds}, {"stages", stages}},
        "job " + job + " finished in " + seconds_text(seconds) + " s" + times);
}

void EventLog::failed(const std::string& job, const std::string& code, const std::string& message) {
  write(LogLevel::error, "failed", job, {{"code", code}, {"message", printable(message)}},
        "job " + job + " failed: " + code + ": " + message);
}

void EventLog::canceled(const std::string& job) {
  write(LogLevel::info, "canceled", job, json::object(), "job " + job + " canceled");
}

void EventLog::requeued(const std::string& job, const std::string& device,
                        const std::string& message) {
  write(LogLevel::warn, "requeued", job, {{"device", device}, {"message", printable(message)}},
        "job " + job + " back in the queue: device " + device + " failed: " + message);
}

void EventLog::quarantined(const std::string& device, int failures, const std::string& message) {
  write(LogLevel::error, "quarantined", "",
        {{"device", device}, {"failures", failures}, {"message", printable(message)}},
        "device " + device + " quarantined after " + std::to_string(failures) +
            " failed attempts in a row (the last: " + message +
            "); it takes no more jobs until the daemon restarts");
}

}  // namespace hbake::service
