#include "service/data_dir.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <mutex>
#include <tuple>
#include <variant>

#include "bake/pipeline.hpp"
#include "bake/plan_json.hpp"
#include "common/durable_file.hpp"
#include "common/error.hpp"
#include "common/sha256.hpp"
#include "store/sqlite_job_store.hpp"

namespace hbake::service {
namespace fs = std::filesystem;
using nlohmann::json;
using store::SqliteJobStore;

namespace {

constexpr const char* kStoreFile = "jobs.sqlite";

std::vector<std::byte> text_bytes(const std::string& text) {
  const auto* p = reinterpret_cast<const std::byte*>(text.data());
  return {p, p + text.size()};
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The job's folders under DATA/jobs (names starting with '.' are not jobs).
std::vector<fs::path> job_folders(const fs::path& data_dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::directory_iterator it(data_dir / "jobs", ec), end; !ec && it != end; it.increment(ec))
    if (it->is_directory() && it->path().filename().string().rfind('.', 0) != 0)
      out.push_back(it->path());
  std::sort(out.begin(), out.end());
  return out;
}

std::chrono::system_clock::time_point mtime(const fs::path& p) {
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0) return std::chrono::system_clock::now();
  return std::chrono::system_clock::from_time_t(st.st_mtim.tv_sec) +
         std::chrono::duration_cast<std::chrono::system_clock::duration>(
             std::chrono::nanoseconds(st.st_mtim.tv_nsec));
}

std::optional<json> read_json(const fs::path& p) {
  const std::string text = read_text(p);
  if (text.empty() || !json::accept(text)) return std::nullopt;
  return json::parse(text);
}

// The manifest's outputs when every file it lists is there with its size and SHA-256.
std::optional<json> verified_outputs(const fs::path& out_dir, const json& manifest) {
  if (!manifest.is_object() || !manifest.contains("outputs") || !manifest["outputs"].is_array() ||
      manifest["outputs"].empty())
    return std::nullopt;
  for (const auto& o : manifest["outputs"]) {
    if (!o.is_object() || !o.contains("file") || !o["file"].is_string()) return std::nullopt;
    const std::string file = o["file"];
    if (file.find('/') != std::string::npos) return std::nullopt;
    const std::string bytes = read_text(out_dir / file);
    if (!o.contains("bytes") || o["bytes"] != bytes.size() ||
        o.value("sha256", std::string()) != sha256_hex(bytes))
      return std::nullopt;
  }
  return manifest["outputs"];
}

// The record a job folder describes, or why it cannot be rebuilt.
std::variant<JobRecord, std::string> record_from_folder(const fs::path& folder) {
  const std::string id = folder.filename().string();
  if (!fs::is_regular_file(folder / "input")) return std::string("no input file");
  if (const auto saved = read_json(folder / "job.json"); saved && saved->contains("input") &&
                                                         (*saved)["input"].contains("albedo") &&
                                                         !fs::is_regular_file(folder / "albedo"))
    return std::string("no albedo file");
  const auto manifest = read_json(folder / "out" / "manifest.json");
  JobRecord job;
  job.id = id;
  if (const auto saved = read_json(folder / "job.json")) {
    try {
      job.created_at = saved->at("created_at").get<std::string>();
      job.priority = saved->at("priority").get<int>();
      load_typed_job(job, saved->at("spec"), saved->value("plan", nlohmann::json()));
      job.device_constraint = saved->at("device_constraint").get<std::string>();
      job.input = saved->at("input");
      job.idempotency_key = saved->value("idempotency_key", std::string());
      job.request_hash = saved->value("request_hash", std::string());
      job.tenant = saved->value("tenant", std::string());
      job.warnings = saved->value("warnings", json::array());
      job.notify = saved->value("notify", std::string());
    } catch (const json::exception& e) {
      return std::string("job.json is incomplete: ") + e.what();
    }
  } else if (manifest && manifest->contains("spec") && manifest->contains("input")) {
    // A folder from before job.json: a finished bake's manifest has the spec and the input.
    const json& spec = (*manifest)["spec"];
    load_typed_job(job, spec, nullptr);
    job.priority = spec.value("priority", 50);
    job.device_constraint = spec.value("device", std::string("any"));
    job.input = (*manifest)["input"];
    job.created_at = utc_time(mtime(folder / "input"));
    job.request_hash = request_hash(spec, inputs_digest(job.input));
  } else {
    return std::string("no job.json and no manifest: its spec is not on disk");
  }
  const auto outputs =
      manifest ? verified_outputs(folder / "out", *manifest) : std::optional<json>();
  if (outputs) {
    job.state = JobState::succeeded;
    job.outputs = *outputs;
    job.stages = manifest->value("stages", json::array());
    job.progress = 1.0;
    job.stage = "done";
    if (manifest->contains("device") && (*manifest)["device"].is_object())
      job.device = (*manifest)["device"].value("id", std::string());
    job.attempts = 1;
    job.finished_at = utc_time(mtime(folder / "out" / "manifest.json"));
  } else {
    job.state = JobState::queued;
  }
  return job;
}

// jobs.sqlite and its -wal / -shm, renamed with `suffix`; returns the new main file's name.
std::string move_store_aside(const fs::path& data_dir, const std::string& suffix) {
  std::string moved;
  for (const char* tail : {"", "-wal", "-shm"}) {
    const fs::path from = data_dir / (std::string(kStoreFile) + tail);
    if (!fs::exists(from)) continue;
    const fs::path to = data_dir / (std::string(kStoreFile) + suffix + tail);
    std::error_code ec;
    fs::rename(from, to, ec);
    if (ec)
      throw Error(ErrorCode::io, "cannot move '" + from.string() + "' aside to '" + to.string() +
                                     "': " + ec.message());
    if (*tail == '\0') moved = to.string();
  }
  sync_directory(data_dir);
  return moved;
}

bool store_missing_or_empty(const fs::path& data_dir) {
  std::error_code ec;
  const auto size = fs::file_size(data_dir / kStoreFile, ec);
  return ec || size == 0;
}

}  // namespace

DataDirLock::DataDirLock(const fs::path& data_dir) {
  const fs::path path = data_dir / "hbaked.lock";
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0)
    throw Error(ErrorCode::io,
                "cannot open lock file '" + path.string() + "': " + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    char buf[32] = {};
    const ssize_t n = ::pread(fd_, buf, sizeof buf - 1, 0);
    ::close(fd_);
    fd_ = -1;
    std::string holder = n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
    while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
    if (err == EWOULDBLOCK)
      throw Error(ErrorCode::io, "data dir '" + data_dir.string() + "' is in use: '" +
                                     path.string() + "' is locked by pid " +
                                     (holder.empty() ? std::string("?") : holder) +
                                     " (another hbaked on the same data dir)");
    throw Error(ErrorCode::io, "cannot lock '" + path.string() + "': " + std::strerror(err));
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd_, 0) != 0 ||
      ::pwrite(fd_, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
    const int err = errno;
    ::close(fd_);
    throw Error(ErrorCode::io,
                "cannot write lock file '" + path.string() + "': " + std::strerror(err));
  }
}

DataDirLock::~DataDirLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the flock; the file stays (removing it would race)
}

fs::path job_dir(const fs::path& data_dir, const std::string& id) {
  return data_dir / "jobs" / id;
}

fs::path attempt_out_dir(const fs::path& data_dir, const std::string& id, int attempt) {
  return job_dir(data_dir, id) / ("attempt-" + std::to_string(attempt));
}

void remove_superseded_attempts(const fs::path& data_dir, const std::string& id, int attempt) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(job_dir(data_dir, id), ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("attempt-", 0) != 0) continue;
    const std::string n = name.substr(8);
    if (!n.empty() && n.size() < 10 && std::all_of(n.begin(), n.end(), ::isdigit) &&
        std::stoi(n) < attempt)
      remove_all_durably(e.path());
  }
}

fs::path output_path(const fs::path& data_dir, const std::string& id, int attempt,
                     const std::string& file) {
  const fs::path out = job_dir(data_dir, id) / "out" / file;
  const fs::path pending = attempt_out_dir(data_dir, id, attempt) / file;
  std::error_code ec;
  // Twice: a rename between the two looks of the first pass is seen by the second.
  for (int pass = 0; pass < 2; ++pass) {
    if (fs::exists(out, ec)) return out;
    if (fs::exists(pending, ec)) return pending;
  }
  return out;
}

PipelineRequest job_pipeline_request(const std::filesystem::path& data_dir, const JobRecord& job,
                                     std::int64_t max_pixels, int attempt) {
  PipelineRequest req;
  const auto dir = job_dir(data_dir, job.id);
  req.height_path = dir / "input";
  req.height_name = job.input.value("filename", std::string("height"));
  if (job.input.contains("albedo") && job.input["albedo"].is_object()) {
    req.albedo_path = dir / "albedo";
    req.albedo_name = job.input["albedo"].value("filename", std::string("albedo"));
  }
  req.max_pixels = max_pixels;
  req.out_dir = attempt_out_dir(data_dir, job.id, attempt);
  req.spec = readable_spec(job);
  req.plan = job.plan;
  req.input = job.input;
  req.job_id = job.id;
  return req;
}

void publish_attempt_outputs(const fs::path& data_dir, const std::string& id, int attempt) {
  const fs::path out = job_dir(data_dir, id) / "out";
  remove_all_durably(out);
  std::error_code ec;
  fs::rename(attempt_out_dir(data_dir, id, attempt), out, ec);
  if (ec)
    throw Error(ErrorCode::io, "cannot publish the maps of job " + id + " attempt " +
                                   std::to_string(attempt) + ": " + ec.message());
  sync_directory(job_dir(data_dir, id));
}

void write_job_folder(const fs::path& data_dir, const JobRecord& job,
                      std::span<const std::byte> input,
                      std::optional<std::span<const std::byte>> albedo) {
  const fs::path dir = job_dir(data_dir, job.id);
  const json saved = {{"id", job.id},
                      {"created_at", job.created_at},
                      {"priority", job.priority},
                      {"spec", spec_json(job)},
                      {"device_constraint", job.device_constraint},
                      {"input", job.input},
                      {"idempotency_key", job.idempotency_key},
                      {"request_hash", job.request_hash},
                      {"tenant", job.tenant},
                      {"warnings", job.warnings},
                      {"notify", job.notify},
                      {"plan", plan_to_json(job.plan)}};
  try {
    create_directories_durably(dir);
    write_file_atomically((dir / "job.json").string(),
                          text_bytes(saved.dump(2, ' ', false, json::error_handler_t::replace)));
    write_file_atomically((dir / "input").string(),
                          std::vector<std::byte>(input.begin(), input.end()));
    if (albedo)
      write_file_atomically((dir / "albedo").string(),
                            std::vector<std::byte>(albedo->begin(), albedo->end()));
  } catch (...) {
    discard_job_folder(data_dir, job.id);
    throw;
  }
}

void remove_job_folder(const fs::path& data_dir, const std::string& id) {
  remove_all_durably(job_dir(data_dir, id));
}

void discard_job_folder(const fs::path& data_dir, const std::string& id) noexcept {
  try {
    remove_job_folder(data_dir, id);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hbaked: cannot remove the folder of failed submission %s: %s\n",
                 id.c_str(), e.what());
  }
}

void check_store_present(const fs::path& data_dir) {
  if (!store_missing_or_empty(data_dir)) return;
  const auto folders = job_folders(data_dir);
  if (folders.empty()) return;
  throw Error(ErrorCode::io,
              "job store '" + (data_dir / kStoreFile).string() + "' is " +
                  (fs::exists(data_dir / kStoreFile) ? "empty" : "missing") + " but " +
                  std::to_string(folders.size()) + " job folder(s) exist in '" +
                  (data_dir / "jobs").string() +
                  "': starting would lose them. Rebuild it with `hbaked store recover "
                  "--data-dir " +
                  data_dir.string() + "`");
}

RecoveryReport recover_store(const fs::path& data_dir) {
  const DataDirLock lock(data_dir);
  RecoveryReport report;
  const fs::path db = data_dir / kStoreFile;
  bool move_aside = fs::exists(db) || fs::exists(data_dir / "jobs.sqlite-wal");
  if (!store_missing_or_empty(data_dir)) {
    std::int64_t jobs = -1;
    try {
      SqliteJobStore existing(db.string());
      jobs = 0;
      for (const auto& [state, n] : existing.counts()) jobs += n;
    } catch (const Error& e) {
      std::fprintf(stderr, "hbaked: %s\n", e.what());  // damaged: rebuilt below
    }
    if (jobs > 0)
      throw Error(ErrorCode::io, "job store '" + db.string() + "' is healthy and holds " +
                                     std::to_string(jobs) +
                                     " job(s): nothing to recover (move it aside first to "
                                     "rebuild it from the job folders)");
  }

  std::vector<JobRecord> records;
  for (const auto& folder : job_folders(data_dir)) {
    auto r = record_from_folder(folder);
    if (auto* why = std::get_if<std::string>(&r))
      report.skipped.push_back(folder.filename().string() + ": " + *why);
    else
      records.push_back(std::move(std::get<JobRecord>(r)));
  }
  // Submission order survives: FIFO within a priority, and the listing's newest-first.
  std::sort(records.begin(), records.end(), [](const JobRecord& a, const JobRecord& b) {
    return std::tie(a.created_at, a.id) < std::tie(b.created_at, b.id);
  });

  const fs::path building = data_dir / "jobs.sqlite.recovering";
  for (const char* tail : {"", "-wal", "-shm"}) fs::remove(building.string() + tail);
  {
    SqliteJobStore fresh(building.string());
    for (const auto& job : records) {
      fresh.restore(job);
      ++(job.state == JobState::succeeded ? report.succeeded : report.queued);
    }
  }  // closed: its WAL is checkpointed into the file and removed
  if (move_aside) {
    std::string stamp = utc_now();
    std::replace(stamp.begin(), stamp.end(), ':', '-');
    report.moved_aside = move_store_aside(data_dir, ".damaged-" + stamp);
  }
  fs::rename(building, db);
  sync_directory(data_dir);
  return report;
}

bool purge_finished_job(JobStore& store, const fs::path& data_dir, const std::string& id) {
  // The record first: a crash in between leaves an orphan folder, never a job without files.
  if (!store.remove(id)) return false;
  remove_job_folder(data_dir, id);
  return true;
}

RetentionSweeper::RetentionSweeper(JobStore& store, fs::path data_dir,
                                   std::chrono::milliseconds retain)
    : store_(store), data_dir_(std::move(data_dir)), retain_(retain) {
  const auto period = std::clamp<std::chrono::milliseconds>(retain / 10, std::chrono::seconds(1),
                                                            std::chrono::minutes(5));
  thread_ = std::jthread([this, period](std::stop_token stop) {
    std::mutex m;
    std::condition_variable_any cv;
    while (!stop.stop_requested()) {
      try {
        sweep();
      } catch (const std::exception& e) {
        std::fprintf(stderr, "hbaked: retention sweep: %s\n", e.what());
      }
      std::unique_lock lock(m);
      cv.wait_for(lock, stop, period, [] { return false; });
    }
  });
}

RetentionSweeper::~RetentionSweeper() {
  thread_.request_stop();
}

int RetentionSweeper::sweep() {
  const std::string cutoff = utc_time(std::chrono::system_clock::now() - retain_);
  int removed = 0;
  for (;;) {
    const auto ids = store_.list_finished_before(cutoff, 100);
    int batch = 0;
    for (const auto& id : ids) batch += purge_finished_job(store_, data_dir_, id) ? 1 : 0;
    removed += batch;
    if (ids.size() < 100 || batch == 0) return removed;
  }
}

}  // namespace hbake::service
