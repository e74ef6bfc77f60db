#include "batch.hpp"

#include <glob.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iterator>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "fetch.hpp"

namespace hbake::client {

namespace fs = std::filesystem;

namespace {

bool is_image_file(const fs::path& p) {
  static const std::set<std::string> kExtensions = {".png",  ".tif", ".tiff", ".exr", ".jpg",
                                                    ".jpeg", ".pfm", ".hdr",  ".pgm", ".ppm",
                                                    ".bmp",  ".tga", ".dpx",  ".sgi"};
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return kExtensions.count(ext) > 0;
}

bool is_pattern(const std::string& s) {
  return s.find_first_of("*?[") != std::string::npos;
}

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw ClientError(ErrorKind::usage, "cannot open height map '" + p.string() + "'");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The item is complete in `folder`: its record has this key and every file it lists is there
// with the recorded SHA-256.
bool already_done(const fs::path& folder, const std::string& key) {
  std::ifstream in(folder / kBatchRecord);
  if (!in) return false;
  const json record = json::parse(in, nullptr, false);
  if (record.is_discarded() || !record.is_object() || !record.contains("key") ||
      !record["key"].is_string() || record["key"] != key || !record.contains("files") ||
      !record["files"].is_array())
    return false;
  try {
    for (const json& f : record["files"]) {
      const std::string file = f.value("file", "");
      if (file.empty() || file.find('/') != std::string::npos ||
          sha256_file(folder / file) != f.value("sha256", ""))
        return false;
    }
  } catch (const ClientError&) {
    return false;  // a listed file is gone
  } catch (const json::exception&) {
    return false;
  }
  return true;
}

void write_record(const fs::path& folder, const std::string& key, const json& job) {
  json files = json::array();
  for (const json& o : job.value("outputs", json::array()))
    files.push_back({{"file", o.value("file", "")}, {"sha256", o.value("sha256", "")}});
  write_file_atomically(
      folder / kBatchRecord,
      json{{"key", key}, {"job", job.value("id", "")}, {"files", files}}.dump(1) + "\n");
}

// POST /v1/jobs, waiting out 429 and 503 answers (queue full, rate limited, draining, busy) as
// Retry-After says (1 s when it does not), at most 30 times, or until `stop` is set.
json submit_with_retry(ApiClient& api, const SubmitRequest& req, bool& found_existing,
                       const std::atomic<bool>* stop) {
  for (int attempt = 1;; ++attempt) {
    try {
      return api.submit(req, &found_existing);
    } catch (const ClientError& e) {
      const bool busy = e.kind() == ErrorKind::http && (e.status() == 429 || e.status() == 503);
      if (!busy || attempt >= 30 || (stop && *stop)) throw;
      std::this_thread::sleep_for(
          std::chrono::seconds(std::clamp(e.retry_after_s().value_or(1), 1, 30)));
    }
  }
}

// Submits the item's job and says how it was obtained. The key finds the job of an earlier run in
// any state: one that failed or was canceled is removed and baked again (the batch is re-run to
// get its maps); one queued, running or succeeded is taken as it is.
json submit_item(ApiClient& api, const SubmitRequest& req, BatchItem& item,
                 const std::atomic<bool>* stop) {
  bool existing = false;
  json submitted = submit_with_retry(api, req, existing, stop);
  const std::string earlier = submitted.value("state", "");
  if (existing && (earlier == "failed" || earlier == "canceled")) {
    api.purge(submitted.value("id", ""));
    submitted = submit_with_retry(api, req, existing, stop);
  }
  item.obtained = existing ? kReattached : kBaked;
  return submitted;
}

// An interrupted item's job: canceled (a finished one answers 409 and is read instead), then
// read until it is final, for up to 5 s (a running job stops within a chunk).
json cancel_in_flight(ApiClient& api, const std::string& id) {
  json job;
  try {
    job = api.cancel(id);
  } catch (const ClientError& e) {
    if (e.kind() != ErrorKind::http || e.status() != 409) throw;
    job = api.job(id);
  }
  for (int i = 0; i < 20 && !is_final_state(string_field(job, "state")); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
    job = api.job(id);
  }
  return job;
}

// One item of the batch, start to end: skipped where an earlier run left its maps in its
// folder, else baked, waited for (each view reported) and fetched, with its record written.
void bake_item(ApiClient& api, const json& spec, const BatchOptions& options, BatchItem& item,
               const std::function<void(const BatchItem&)>& report) {
  SubmitRequest req;
  req.spec = spec;
  req.height_bytes = read_bytes(item.file);
  req.height_filename = item.file.filename().string();
  req.idempotency_key = batch_key(req.height_bytes, spec);
  req.notify = options.notify;
  const fs::path folder = options.out_dir / item.name;
  if (already_done(folder, req.idempotency_key)) {
    item.state = "succeeded";
    item.obtained = kSkipped;
    return;
  }
  const std::atomic<bool>* stop = options.wait.stop;
  const json submitted = submit_item(api, req, item, stop);
  item.job_id = submitted.value("id", "");
  if (item.job_id.empty()) throw ClientError(ErrorKind::protocol, "the server's job has no id");
  json job = wait_for_job(api, item.job_id, options.wait, [&](const JobView& v) {
    item.progress = v;
    item.state = v.state;
    report(item);
  });
  if (!is_final_state(string_field(job, "state")) && !options.keep_running)
    job = cancel_in_flight(api, item.job_id);
  item.state = string_field(job, "state");
  item.bake_seconds =
      seconds_between(string_field(job, "started_at"), string_field(job, "finished_at"));
  if (item.state == "succeeded") {
    fetch_outputs(api, job, FetchOptions{folder, ""});
    write_record(folder, req.idempotency_key, job);
  } else if (!is_final_state(item.state)) {
    item.error = options.keep_running ? "interrupted: left " + item.state + " on the server"
                                      : "interrupted: still " + item.state + " after its cancel";
  } else {
    const json err = job.value("error", json());
    item.error = err.is_object() && err.contains("message") && err["message"].is_string()
                     ? err["message"].get<std::string>()
                     : "the job was " + item.state;
    if (stop && *stop && item.state == "canceled") item.error = "interrupted: canceled";
  }
}

// An item's error in words: the field it concerns first, unless the message already starts so.
std::string item_error(const ClientError& e) {
  return e.field().empty() || e.message().rfind(e.field() + ":", 0) == 0
             ? e.message()
             : e.field() + ": " + e.message();
}

}  // namespace

std::vector<fs::path> expand_batch_inputs(const std::vector<std::string>& inputs) {
  std::vector<fs::path> out;
  std::set<fs::path> seen;
  auto add = [&](const fs::path& p) {
    const fs::path key = fs::weakly_canonical(p);
    if (seen.insert(key).second) out.push_back(p);
  };
  for (const std::string& in : inputs) {
    std::error_code ec;
    if (fs::is_directory(in, ec)) {
      std::vector<fs::path> files;
      for (const auto& e : fs::directory_iterator(in, ec))
        if (e.is_regular_file(ec) && is_image_file(e.path())) files.push_back(e.path());
      if (ec)
        throw ClientError(ErrorKind::usage, "cannot list folder '" + in + "': " + ec.message());
      if (files.empty())
        throw ClientError(ErrorKind::usage, "folder '" + in + "' holds no image files");
      std::sort(files.begin(), files.end());
      for (const auto& f : files) add(f);
    } else if (fs::is_regular_file(in, ec)) {
      add(in);
    } else if (is_pattern(in)) {
      glob_t g{};
      const int rc = ::glob(in.c_str(), 0, nullptr, &g);
      std::vector<fs::path> files;
      for (std::size_t i = 0; rc == 0 && i < g.gl_pathc; ++i)
        if (fs::is_regular_file(g.gl_pathv[i], ec)) files.emplace_back(g.gl_pathv[i]);
      ::globfree(&g);
      if (files.empty()) throw ClientError(ErrorKind::usage, "'" + in + "' matches no file");
      for (const auto& f : files) add(f);
    } else {
      throw ClientError(ErrorKind::usage, "no such file or folder '" + in + "'");
    }
  }
  return out;
}

std::vector<std::string> batch_names(const std::vector<fs::path>& files) {
  // Unique even ignoring case (two folders that differ in case are one on some file systems).
  auto folded = [](std::string s) {
    std::transform(s.begin(), s.end(), s.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return s;
  };
  std::set<std::string> taken;
  std::vector<std::string> out;
  for (std::size_t i = 0; i < files.size(); ++i) {
    std::string base = files[i].stem().string();
    if (base.empty() || base == "." || base == "..") base = "item" + std::to_string(i + 1);
    std::string name = base;
    for (int n = 2; taken.count(folded(name)); ++n) name = base + "-" + std::to_string(n);
    taken.insert(folded(name));
    out.push_back(name);
  }
  return out;
}

std::string batch_key(const std::string& height_bytes, const json& spec) {
  // nlohmann's dump() of an object is compact with its keys sorted (std::map).
  return "hbake-batch-" + sha256_bytes(sha256_bytes(height_bytes) + "\n" + spec.dump());
}

std::optional<double> seconds_between(const std::string& a, const std::string& b) {
  // Whole seconds through timegm, the fraction apart; both must end in Z (UTC).
  auto parse = [](const std::string& t) -> std::optional<double> {
    std::tm tm{};
    int consumed = 0;
    if (std::sscanf(t.c_str(), "%4d-%2d-%2dT%2d:%2d:%2d%n", &tm.tm_year, &tm.tm_mon, &tm.tm_mday,
                    &tm.tm_hour, &tm.tm_min, &tm.tm_sec, &consumed) != 6 ||
        t.empty() || t.back() != 'Z')
      return std::nullopt;
    tm.tm_year -= 1900;
    tm.tm_mon -= 1;
    double fraction = 0.0;
    const std::size_t from = static_cast<std::size_t>(consumed);
    const std::string rest = t.substr(from, t.size() - 1 - std::min(from, t.size() - 1));
    if (!rest.empty()) {
      if (rest[0] != '.' || rest.size() < 2 ||
          rest.find_first_not_of("0123456789", 1) != std::string::npos)
        return std::nullopt;
      fraction = std::stod("0" + rest);
    }
    return static_cast<double>(::timegm(&tm)) + fraction;
  };
  const auto ta = parse(a), tb = parse(b);
  if (!ta || !tb) return std::nullopt;
  return *tb - *ta;
}

std::vector<BatchItem> run_batch(const ClientOptions& client, const std::vector<fs::path>& files,
                                 const json& spec, const BatchOptions& options,
                                 const std::function<void(const BatchItem&)>& on_update) {
  if (options.jobs < 1) throw ClientError(ErrorKind::usage, "--jobs: must be at least 1");
  std::vector<BatchItem> items;
  const auto names = batch_names(files);
  for (std::size_t i = 0; i < files.size(); ++i) {
    BatchItem item;
    item.file = files[i];
    item.name = names[i];
    items.push_back(std::move(item));
  }
  std::mutex mu;
  const std::function<void(const BatchItem&)> report = [&](const BatchItem& item) {
    if (!on_update) return;
    const std::lock_guard<std::mutex> lock(mu);
    on_update(item);
  };
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    std::unique_ptr<ApiClient> api;
    const std::atomic<bool>* stop = options.wait.stop;
    for (std::size_t i = next++; i < items.size() && !(stop && *stop); i = next++) {
      BatchItem& item = items[i];
      const auto t0 = std::chrono::steady_clock::now();
      try {
        if (!api) api = std::make_unique<ApiClient>(client);
        bake_item(*api, spec, options, item, report);
      } catch (const ClientError& e) {
        item.state = "error";
        item.error = item_error(e);
      } catch (const std::exception& e) {
        item.state = "error";
        item.error = e.what();
      }
      item.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      item.ended = true;
      report(item);
    }
  };
  const int n =
      std::min<int>(options.jobs, static_cast<int>(std::max<std::size_t>(1, items.size())));
  std::vector<std::thread> threads;
  for (int t = 0; t < n; ++t) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  return items;
}

}  // namespace hbake::client
