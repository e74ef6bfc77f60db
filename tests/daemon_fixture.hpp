// Starts the real `hbaked serve` on an ephemeral loopback port with its own data dir, and stops
// it (SIGTERM, or kill -9 for crash tests). Requests go through cpp-httplib's client.
#pragma once

#include <fcntl.h>
#include <httplib.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

extern char** environ;

namespace hbake::test {

namespace fs = std::filesystem;

// A whole file's bytes (empty if it cannot be read).
inline std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class Daemon {
 public:
  // `stderr_file`: where the daemon's stderr goes (appended to, across restarts); empty: this
  // process's stderr.
  explicit Daemon(fs::path data_dir, std::vector<std::string> extra_args = {},
                  std::string cache_dir = "", fs::path stderr_file = {})
      : data_dir_(std::move(data_dir)),
        extra_(std::move(extra_args)),
        cache_dir_(std::move(cache_dir)),
        stderr_file_(std::move(stderr_file)) {
    // The daemon may close a connection before reading a refused body: writing the rest must
    // fail with EPIPE here, not kill the test.
    ::signal(SIGPIPE, SIG_IGN);
    start();
  }
  ~Daemon() { kill9(); }

  void start() {
    // Daemons sharing a data dir (a PostgreSQL store) each write their port to their own file.
    port_file_ = data_dir_ / "hbaked.port";
    for (std::size_t i = 0; i + 1 < extra_.size(); ++i)
      if (extra_[i] == "--port-file") port_file_ = extra_[i + 1];
    fs::remove(port_file_);
    std::vector<std::string> args = {HBAKE_HBAKED,  "serve",      "--listen",
                                     "127.0.0.1:0", "--data-dir", data_dir_.string()};
    args.insert(args.end(), extra_.begin(), extra_.end());
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    std::vector<std::string> env_store;
    for (char** e = environ; *e; ++e)
      if (cache_dir_.empty() || std::string(*e).rfind("HBAKE_CACHE_DIR=", 0) != 0)
        env_store.emplace_back(*e);
    if (!cache_dir_.empty()) env_store.push_back("HBAKE_CACHE_DIR=" + cache_dir_);
    std::vector<char*> envp;
    for (auto& e : env_store) envp.push_back(e.data());
    envp.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    if (!stderr_file_.empty())
      posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, stderr_file_.c_str(),
                                       O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), envp.data()) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
    // The daemon writes its bound port once the socket is bound.
    for (int i = 0; i < 600 && port_ == 0; ++i) {
      std::ifstream in(port_file_);
      if (in >> port_) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }

  int port() const { return port_; }
  pid_t pid() const { return pid_; }

  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_connection_timeout(5);
    c.set_read_timeout(30);
    c.set_write_timeout(10);
    return c;
  }

  // Waits until /livez answers (the socket listens).
  bool wait_live() const {
    for (int i = 0; i < 500; ++i) {
      auto c = client();
      if (auto r = c.Get("/livez"); r && r->status == 200) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  bool wait_ready() const {
    for (int i = 0; i < 1000; ++i) {
      auto c = client();
      if (auto r = c.Get("/readyz"); r && r->status == 200) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }

  // SIGTERM and wait; returns the exit status (or -1).
  int terminate(std::chrono::seconds timeout = std::chrono::seconds(30)) {
    if (pid_ <= 0) return -1;
    ::kill(pid_, SIGTERM);
    return wait_exit(timeout);
  }
  int wait_exit(std::chrono::seconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    int status = 0;
    while (std::chrono::steady_clock::now() < deadline) {
      const pid_t r = waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        pid_ = -1;
        port_ = 0;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -2;  // still running
  }
  void kill9() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    port_ = 0;
  }

 private:
  fs::path data_dir_;
  fs::path port_file_;
  std::vector<std::string> extra_;
  std::string cache_dir_;
  fs::path stderr_file_;
  pid_t pid_ = -1;
  int port_ = 0;
};

// Events of a job's SSE stream, parsed, until the stream ends.
inline std::vector<std::pair<std::string, nlohmann::json>> read_events(
    Daemon& d, const std::string& id, std::function<void()> on_first = {}) {
  std::vector<std::pair<std::string, nlohmann::json>> events;
  std::string buffer;
  auto c = d.client();
  c.Get(("/v1/jobs/" + id + "/events").c_str(), [&](const char* data, std::size_t n) {
    buffer.append(data, n);
    for (std::size_t end; (end = buffer.find("\n\n")) != std::string::npos;) {
      const std::string block = buffer.substr(0, end);
      buffer.erase(0, end + 2);
      if (block.rfind(":", 0) == 0) continue;  // keepalive comment
      std::string event, data_line;
      std::size_t pos = 0;
      while (pos < block.size()) {
        std::size_t nl = block.find('\n', pos);
        if (nl == std::string::npos) nl = block.size();
        const std::string line = block.substr(pos, nl - pos);
        if (line.rfind("event: ", 0) == 0) event = line.substr(7);
        if (line.rfind("data: ", 0) == 0) data_line = line.substr(6);
        pos = nl + 1;
      }
      events.emplace_back(event, nlohmann::json::parse(data_line));
      if (events.size() == 1 && on_first) on_first();
    }
    return true;
  });
  return events;
}

}  // namespace hbake::test
