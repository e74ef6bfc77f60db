// The daemon's log of what happens to its devices and jobs: one line per event on stderr, plain
// text (the default) or one JSON object per line (--log-format json, for Loki or ELK: time in
// ISO 8601 UTC, level, event, job and the event's own fields), below --log-level left out.
// Thread-safe: each line is written whole. Text taken from inputs (filenames, error messages)
// is printable ASCII in both formats (common/error.hpp printable).
#pragma once

#include <cstdint>
#include <cstdio>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace hbake::service {

enum class LogFormat { text, json };
enum class LogLevel { error, warn, info };  // each level shows itself and those before it

class EventLog {
 public:
  explicit EventLog(LogFormat format = LogFormat::text, LogLevel level = LogLevel::info,
                    std::FILE* out = stderr)
      : format_(format), level_(level), out_(out) {}

  // A device at start.
  void device(const std::string& id, const std::string& name, const std::string& kind);
  // A submission stored: its input's filename and size, the maps it asks for.
  void accepted(const std::string& job, const std::string& filename, std::int64_t bytes,
                const nlohmann::json& outputs);
  void started(const std::string& job, const std::string& device, int attempt);
  // `stages`: the job's stages as its record lists them ([{"name", "seconds"}]).
  void finished(const std::string& job, double seconds, const nlohmann::json& stages);
  void failed(const std::string& job, const std::string& code, const std::string& message);
  void canceled(const std::string& job);
  // An attempt's device failed and the job went back to the queue for another device.
  void requeued(const std::string& job, const std::string& device, const std::string& message);
  // A device quarantined after failing attempts in a row.
  void quarantined(const std::string& device, int failures, const std::string& message);

  // Any event: `fields` (an object) beside time, level, event and job (left out when empty) in
  // JSON; `text` the line in plain text, after "hbaked: ".
  void write(LogLevel level, std::string_view event, const std::string& job,
             const nlohmann::json& fields, const std::string& text);

 private:
  LogFormat format_;
  LogLevel level_;
  std::FILE* out_;
  std::mutex mutex_;
};

const char* log_level_name(LogLevel level);

}  // namespace hbake::service
