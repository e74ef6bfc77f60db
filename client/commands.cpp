#include "commands.hpp"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>

#include "batch.hpp"
#include "fetch.hpp"

namespace hbake::client {

namespace {

std::string str(const json& j, const char* key) {
  return j.is_object() && j.contains(key) && j[key].is_string() ? j[key].get<std::string>() : "";
}

std::string with_field(const std::string& field, const std::string& message) {
  // The server's messages usually start with the field already ("borders: 'mirror' is ...").
  if (field.empty() || message.rfind(field + ":", 0) == 0) return message;
  return field + ": " + message;
}

std::string read_file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ClientError(ErrorKind::usage, "cannot open height map '" + path + "'");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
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

}  // namespace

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

bool is_batch(const SubmitArgs& args) {
  if (args.heights.size() != 1 || args.jobs > 0) return true;
  std::error_code ec;
  const std::string& h = args.heights[0];
  return std::filesystem::is_directory(h, ec) ||
         (h.find_first_of("*?[") != std::string::npos && !std::filesystem::exists(h, ec));
}

Commands::Commands(GlobalOptions options, Console console)
    : options_(std::move(options)), console_(console), api_(options_.client) {}

int Commands::submit(const SubmitArgs& args) {
  SubmitRequest req;
  try {
    req.spec = cli::spec_from_flags(args.spec);
  } catch (const cli::SpecFileError& e) {
    throw ClientError(ErrorKind::usage, e.what());
  }
  if (is_batch(args)) return batch(args, req.spec);
  const std::string& height = args.heights.at(0);
  req.height_bytes = read_file_bytes(height);
  req.height_filename = std::filesystem::path(height).filename().string();
  if (args.spec.albedo_file) {
    req.albedo_bytes = read_file_bytes(*args.spec.albedo_file);
    req.albedo_filename = std::filesystem::path(*args.spec.albedo_file).filename().string();
  }
  req.idempotency_key = args.idempotency_key;
  const json job = api_.submit(req);
  const std::string id = str(job, "id");
  if (id.empty()) throw ClientError(ErrorKind::protocol, "the server's job has no id");
  if (!args.wait) {
    if (options_.json)
      console_.out << job.dump(2) << "\n";
    else
      console_.out << id << "\n";
    return kExitOk;
  }
  if (!options_.json) console_.out << id << "\n" << std::flush;
  return watch(id, args.out_dir);
}

int Commands::batch(const SubmitArgs& args, const json& spec) {
  if (args.out_dir.empty())
    throw ClientError(ErrorKind::usage,
                      "--out: a batch needs --out DIR (each map into DIR/<name>/)");
  if (!args.idempotency_key.empty())
    throw ClientError(
        ErrorKind::usage,
        "--idempotency-key: a batch derives one key per map (its SHA-256 and the spec)");
  if (args.spec.albedo_file)
    throw ClientError(ErrorKind::usage,
                      "--albedo: one albedo image cannot serve a batch of height maps; submit "
                      "maps with albedo images one at a time");
  const auto files = expand_batch_inputs(args.heights);
  BatchOptions options{args.out_dir, args.jobs > 0 ? args.jobs : 4, options_.wait};
  std::ostream& err = console_.err;
  std::size_t finished = 0, bad = 0;
  std::map<std::string, int> running;  // name -> percent, of the items in flight
  const std::size_t total = files.size();
  std::size_t width = 4;
  for (const auto& n : batch_names(files)) width = std::max(width, n.size());
  // The overall bar (terminal only), with the items in flight.
  auto bar = [&] {
    const int cells = 30;
    const int full = total ? static_cast<int>(cells * finished / total) : cells;
    err << "\r[" << std::string(static_cast<std::size_t>(full), '#')
        << std::string(static_cast<std::size_t>(cells - full), '.') << "] " << finished << "/"
        << total << " done" << (bad ? ", " + std::to_string(bad) + " not succeeded" : "");
    for (const auto& [name, pct] : running) err << "  " << name << " " << pct << "%";
    err << "\x1b[K" << std::flush;
  };
  // One line per item when it ends; in between only the bar moves.
  auto on_update = [&](const BatchItem& item) {
    const bool final =
        item.cached || item.state == "error" || (is_final_state(item.state) && item.seconds > 0);
    if (!final) {
      const int pct = item.progress.fraction ? static_cast<int>(*item.progress.fraction * 100) : 0;
      const auto it = running.find(item.name);
      if (item.state == "running" && (it == running.end() || it->second != pct)) {
        running[item.name] = pct;
        if (console_.err_is_tty) bar();
      }
      return;
    }
    running.erase(item.name);
    ++finished;
    bad += item.state != "succeeded";
    std::string line = item.cached
                           ? "succeeded (already in " + (options.out_dir / item.name).string() + ")"
                           : item.state;
    if (!item.cached) {
      char secs[32];
      std::snprintf(secs, sizeof secs, " %.1f s", item.seconds);
      line += secs;
    }
    if (!item.job_id.empty()) line += "  job " + item.job_id;
    if (!item.error.empty()) line += ": " + item.error;
    std::string name = item.name;
    name.resize(width, ' ');
    if (console_.err_is_tty) err << "\r\x1b[K";
    err << name << "  " << line << "\n";
    if (console_.err_is_tty)
      bar();
    else
      err << "batch: " << finished << "/" << total << " done"
          << (bad ? ", " + std::to_string(bad) + " not succeeded" : "") << "\n";
  };
  const auto items = run_batch(options_.client, files, spec, options, on_update);
  if (console_.err_is_tty) err << "\n";
  bool all_ok = true;
  if (options_.json) {
    json out = json::array();
    for (const auto& i : items) {
      out.push_back({{"name", i.name},
                     {"file", i.file.string()},
                     {"state", i.state},
                     {"job", i.job_id.empty() ? json() : json(i.job_id)},
                     {"seconds", i.seconds},
                     {"cached", i.cached},
                     {"error", i.error.empty() ? json() : json(i.error)}});
      all_ok = all_ok && i.state == "succeeded";
    }
    console_.out << out.dump(2) << "\n";
  } else {
    char row[512];
    std::snprintf(row, sizeof row, "%-*s  %-10s %8s  %s\n", static_cast<int>(width), "NAME",
                  "STATE", "SECONDS", "ERROR");
    console_.out << row;
    for (const auto& i : items) {
      std::snprintf(row, sizeof row, "%-*s  %-10s %8.1f  %s\n", static_cast<int>(width),
                    i.name.c_str(), (i.cached ? "done" : i.state).c_str(), i.seconds,
                    i.error.c_str());
      console_.out << row;
      all_ok = all_ok && i.state == "succeeded";
    }
  }
  return all_ok ? kExitOk : kExitFailed;
}

int Commands::watch(const std::string& id, const std::string& out_dir) {
  json job;
  {
    ProgressReporter progress(console_.err, console_.err_is_tty);
    job = wait_for_job(api_, id, options_.wait, [&](const JobView& v) { progress.update(v); });
  }
  return finish(job, out_dir);
}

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

int Commands::status(const std::string& id) {
  const json job = api_.job(id);
  if (options_.json) {
    console_.out << job.dump(2) << "\n";
    return kExitOk;
  }
  std::ostream& o = console_.out;
  o << "id        " << str(job, "id") << "\n";
  o << "state     " << str(job, "state") << "\n";
  if (const std::string p = progress_text(job); !p.empty()) o << "progress  " << p << "\n";
  if (job.contains("priority")) o << "priority  " << job["priority"].dump() << "\n";
  if (!str(job, "device").empty()) o << "device    " << str(job, "device") << "\n";
  if (job.contains("input") && job["input"].is_object())
    o << "input     " << str(job["input"], "filename") << "\n";
  o << "created   " << str(job, "created_at") << "\n";
  if (!str(job, "finished_at").empty()) o << "finished  " << str(job, "finished_at") << "\n";
  if (job.contains("error") && job["error"].is_object())
    o << "error     " << with_field(str(job["error"], "field"), str(job["error"], "message"))
      << " (" << str(job["error"], "code") << ")\n";
  if (job.contains("outputs") && job["outputs"].is_array())
    for (const json& out : job["outputs"])
      o << "output    " << str(out, "file") << " (" << out.value("bytes", json()).dump()
        << " bytes)\n";
  return kExitOk;
}

int Commands::fetch(const FetchArgs& args) {
  const json job = api_.job(args.id);
  const std::string state = str(job, "state");
  if (state != "succeeded") {
    if (is_final_state(state)) return finish(job, "");
    console_.err << "hbake: error: job " << args.id << " is " << state
                 << ", not succeeded; follow it with `hbake watch " << args.id << "`\n";
    return kExitFailed;
  }
  const auto files = fetch_outputs(api_, job, FetchOptions{args.out_dir, args.format});
  if (options_.json) {
    json list = json::array();
    for (const auto& f : files) list.push_back(f.string());
    console_.out << json{{"id", args.id}, {"files", list}}.dump(2) << "\n";
  } else {
    for (const auto& f : files) console_.out << f.string() << "\n";
  }
  return kExitOk;
}

int Commands::cancel(const std::string& id) {
  const json job = api_.cancel(id);
  if (options_.json)
    console_.out << job.dump(2) << "\n";
  else
    console_.out << str(job, "id") << " " << str(job, "state") << "\n";
  return kExitOk;
}

int Commands::list(const ListQuery& query) {
  const json page = api_.list(query);
  if (options_.json) {
    console_.out << page.dump(2) << "\n";
    return kExitOk;
  }
  char line[256];
  std::snprintf(line, sizeof line, "%-18s %-10s %4s  %-24s %s\n", "ID", "STATE", "PRI", "CREATED",
                "PROGRESS");
  console_.out << line;
  if (page.contains("jobs") && page["jobs"].is_array())
    for (const json& j : page["jobs"]) {
      std::snprintf(line, sizeof line, "%-18s %-10s %4s  %-24s %s\n", str(j, "id").c_str(),
                    str(j, "state").c_str(), j.value("priority", json()).dump().c_str(),
                    str(j, "created_at").c_str(), progress_text(j).c_str());
      console_.out << line;
    }
  if (const std::string token = str(page, "next_page_token"); !token.empty())
    console_.err << "more: hbake list --page-token " << token << "\n";
  return kExitOk;
}

int Commands::devices() {
  const json d = api_.devices();
  if (options_.json) {
    console_.out << d.dump(2) << "\n";
    return kExitOk;
  }
  if (!d.contains("devices") || !d["devices"].is_array() || d["devices"].empty()) {
    console_.out << "no devices\n";
    return kExitOk;
  }
  for (const json& dev : d["devices"]) {
    // A farm's devices by their farm-wide name (host/id); a daemon from before farms: its id.
    const std::string id =
        str(dev, "qualified_id").empty() ? str(dev, "id") : str(dev, "qualified_id");
    console_.out << id << "\t" << str(dev, "kind") << "\t" << str(dev, "state") << "\t"
                 << str(dev, "name");
    if (!str(dev, "job").empty()) console_.out << "\tjob " << str(dev, "job");
    console_.out << "\n";
  }
  return kExitOk;
}

}  // namespace hbake::client
