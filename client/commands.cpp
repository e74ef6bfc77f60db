// What the commands' files share: the text helpers, the ending of a followed job (finish), the
// error lines and exit codes, and the one catch ladder. Each command is in <name>_command.cpp.
#include "commands.hpp"

#include <cstdio>
#include <utility>

#include "fetch.hpp"

namespace hbake::client {

namespace detail {

std::string str(const json& j, const char* key) {
  return string_field(j, key);
}

std::string with_field(const std::string& field, const std::string& message) {
  // The server's messages usually start with the field already ("borders: 'mirror' is ...").
  if (field.empty() || message.rfind(field + ":", 0) == 0) return message;
  return field + ": " + message;
}

std::string progress_text(const json& job) {
  JobView v;
  apply_update(v, job);
  std::string s;
  if (v.fraction) s += std::to_string(static_cast<int>(*v.fraction * 100.0 + 1e-9)) + "%";
  if (!v.stage.empty()) s += (s.empty() ? "" : " ") + v.stage;
  if (v.eta_seconds) {
    char buf[32];
    std::snprintf(buf, sizeof buf, ", ETA %.1f s", *v.eta_seconds);
    s += buf;
  }
  return s;
}

}  // namespace detail

using detail::str;
using detail::with_field;

std::string error_line(const ClientError& e) {
  std::string line = "hbake: error: " + with_field(e.field(), e.message());
  if (e.retry_after_s()) line += " (retry after " + std::to_string(*e.retry_after_s()) + " s)";
  return line;
}

int exit_code_for(const ClientError& e) {
  switch (e.kind()) {
    case ErrorKind::unreachable:
      return kExitUnreachable;
    case ErrorKind::usage:
      return kExitUsage;
    case ErrorKind::http:
      // 429 (queue full) is the server's state, not the request's fault.
      return e.status() >= 400 && e.status() < 500 && e.status() != 429 ? kExitUsage : kExitFailed;
    default:
      return kExitFailed;
  }
}

int run_guarded(std::ostream& err, const std::function<int()>& command) {
  try {
    return command();
  } catch (const ClientError& e) {
    err << error_line(e) << "\n";
    return exit_code_for(e);
  } catch (const std::exception& e) {
    err << "hbake: error: " << e.what() << "\n";
    return kExitFailed;
  }
}

Commands::Commands(GlobalOptions options, Console console)
    : options_(std::move(options)), console_(console), api_(options_.client) {}

int Commands::finish(const json& job, const std::string& out_dir) {
  const std::string id = str(job, "id");
  const std::string state = str(job, "state");
  if (state == "succeeded" && !out_dir.empty()) {
    const auto files = fetch_outputs(api_, job, FetchOptions{out_dir, ""});
    if (!options_.json)
      for (const auto& f : files) console_.out << f.string() << "\n";
  }
  if (options_.json) console_.out << job.dump(2) << "\n";
  if (state == "succeeded") return kExitOk;
  if (state == "canceled") {
    console_.err << "hbake: job " << id << " was canceled\n";
    return kExitCanceled;
  }
  const json error = job.contains("error") ? job["error"] : json();
  std::string message = with_field(str(error, "field"), str(error, "message"));
  if (message.empty()) message = "no reason given";
  if (!str(error, "code").empty()) message += " (" + str(error, "code") + ")";
  console_.err << "hbake: error: job " << id << " failed: " << message << "\n";
  return kExitFailed;
}

}  // namespace hbake::client
