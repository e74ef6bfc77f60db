// The `hbake` commands over ApiClient: each prints its result and returns the exit code, so
// main() only parses flags. Output goes to the streams in Console, which tests replace. Each
// command's member is defined in its own file beside its flags (<name>_command.cpp, command.hpp);
// this unit holds what they share: the types, finish, the error lines and the one catch ladder.
#pragma once

#include <functional>
#include <ostream>
#include <string>
#include <vector>

#include "api_client.hpp"
#include "job_watch.hpp"
#include "spec/spec_flags.hpp"

namespace hbake::client {

// The documented exit codes (client/README.md).
enum ExitCode : int {
  kExitOk = 0,
  kExitFailed = 1,       // the job failed, or the server erred (5xx, 429, broken reply)
  kExitUsage = 2,        // bad arguments, including a spec the server refused (4xx)
  kExitUnreachable = 3,  // no server at --server
  kExitCanceled = 4,
};

struct Console {
  std::ostream& out;  // results: ids, tables, JSON
  std::ostream& err;  // progress and errors
  bool err_is_tty = false;
};

struct GlobalOptions {
  ClientOptions client;
  bool json = false;  // print raw JSON on stdout
  WaitOptions wait;
};

struct SubmitArgs {
  std::vector<std::string> heights;  // one file; several, a folder or a pattern: a batch
  cli::SpecFlags spec;               // --spec FILE and the flags laid over it
  std::string idempotency_key;
  std::string notify;  // a URL the server tells when each job ends (POST of the job)
  bool wait = false;
  std::string out_dir;        // with wait: fetch the outputs here; a batch: DIR/<name>/
  int jobs = 0;               // a batch's jobs in flight (0: not given; 4)
  bool keep_running = false;  // a batch's Ctrl-C leaves its jobs in flight on the server
};

struct FetchArgs {
  std::string id;
  std::string out_dir = ".";
  std::string format;
};

// A submit of several files, a folder, a pattern that names no file itself, or with --jobs:
// a batch (client/batch.hpp).
bool is_batch(const SubmitArgs& args);

class Commands {
 public:
  Commands(GlobalOptions options, Console console);

  int submit(const SubmitArgs& args);  // one map, or a batch (client/batch.hpp)
  int status(const std::string& id);
  int watch(const std::string& id, const std::string& out_dir = {});
  int fetch(const FetchArgs& args);
  int cancel(const std::string& id);
  int list(const ListQuery& query);
  int devices();

 private:
  int finish(const json& job, const std::string& out_dir);  // exit code from a final job
  int batch(const SubmitArgs& args, const json& spec);      // batch_command.cpp

  GlobalOptions options_;
  Console console_;
  ApiClient api_;
};

// "hbake: error: <field>: <message>" (the field only when the message does not start with it).
std::string error_line(const ClientError& e);
int exit_code_for(const ClientError& e);

// Runs `command`, turning any exception into one line on `err` and its exit code: the client's
// single catch ladder.
int run_guarded(std::ostream& err, const std::function<int()>& command);

// Text helpers shared by the commands' files (<name>_command.cpp); not for callers.
namespace detail {

std::string str(const json& j, const char* key);  // j[key] where it is a string, else ""
// "<field>: <message>", unless there is no field or the message already starts with it.
std::string with_field(const std::string& field, const std::string& message);
std::string progress_text(const json& job);  // "42% horizon_integrate, ETA 3.1 s"

}  // namespace detail

}  // namespace hbake::client
