// A real PostgreSQL server for the tests (label cluster): initdb in a temporary directory, pg_ctl
// on a free loopback port, a Unix socket in the same directory, stopped and removed at the end.
// PostgreSQL refuses to run as root, so as root the cluster belongs to the `postgres` user
// (STACK.md) and its commands run through runuser. The binaries: $HBAKE_PG_BIN, or the newest
// /usr/lib/postgresql/<version>/bin. Durability settings are off (fsync, synchronous_commit):
// the tests check coordination, not power cuts.
#pragma once

#include <libpq-fe.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <csignal>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace hbake::testing {

class PgServer {
 public:
  PgServer() {
    namespace fs = std::filesystem;
    bin_ = find_bin();
    dir_ = fs::temp_directory_path() / ("hbake-pg-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    as_root_ = ::geteuid() == 0;
    if (as_root_) shell("chown postgres " + quoted(dir_.string()));
    const std::string initdb = bin_ + "/initdb -D " + quoted((dir_ / "db").string()) +
                               " -A trust -U hbake -E UTF8 --locale=C.UTF-8 --no-sync";
    if (shell(as_postgres(initdb) + " > " + quoted((dir_ / "initdb.log").string()) + " 2>&1") != 0)
      throw std::runtime_error("initdb failed: " + read(dir_ / "initdb.log"));
    for (int tries = 0;; ++tries) {
      port_ = free_port();
      if (start()) break;
      if (tries == 2) throw std::runtime_error("pg_ctl start failed: " + read(dir_ / "server.log"));
    }
  }
  // Stops the server: "fast" (clients disconnected, a clean shutdown) or "immediate" (every
  // process quits at once, as a crash would; recovery runs at the next start). The faults tests
  // (label cluster) take the database away from running daemons with it.
  void stop(const std::string& mode) const {
    if (shell(as_postgres(bin_ + "/pg_ctl -D " + quoted((dir_ / "db").string()) + " -m " + mode +
                          " -w stop") +
              " > /dev/null 2>&1") != 0)
      throw std::runtime_error("pg_ctl stop -m " + mode + " failed");
  }
  // Kills the postmaster with SIGKILL, as the OOM killer would; its backends quit when they see
  // it gone. start() then recovers the database.
  void kill_postmaster() const {
    std::ifstream pid_file(dir_ / "db" / "postmaster.pid");
    long pid = 0;
    if (!(pid_file >> pid) || pid <= 0) throw std::runtime_error("no postmaster.pid");
    if (::kill(static_cast<pid_t>(pid), SIGKILL) != 0) throw std::runtime_error("kill failed");
  }
  // start() until it succeeds (backends of a killed postmaster may hold its memory a moment).
  void restart() const {
    for (int tries = 0; !start(); ++tries) {
      if (tries == 20)
        throw std::runtime_error("pg_ctl start failed: " + read(dir_ / "server.log"));
      ::usleep(250 * 1000);
    }
  }
  // Starts it again on its port; false when pg_ctl fails.
  bool start() const {
    const std::string start =
        bin_ + "/pg_ctl -D " + quoted((dir_ / "db").string()) + " -w -t 30 -l " +
        quoted((dir_ / "server.log").string()) + " -o " +
        quoted("-p " + std::to_string(port_) + " -k " + dir_.string() +
               " -c listen_addresses=127.0.0.1 -c fsync=off -c synchronous_commit=off"
               " -c full_page_writes=off -c max_connections=200") +
        " start";
    return shell(as_postgres(start) + " > /dev/null 2>&1") == 0;
  }
  ~PgServer() {
    shell(as_postgres(bin_ + "/pg_ctl -D " + quoted((dir_ / "db").string()) +
                      " -m immediate -w stop") +
          " > /dev/null 2>&1");
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  PgServer(const PgServer&) = delete;
  PgServer& operator=(const PgServer&) = delete;

  int port() const { return port_; }
  std::string url(const std::string& database) const {
    return "postgresql://hbake@127.0.0.1:" + std::to_string(port_) + "/" + database;
  }
  // Runs statements as the superuser on `database` (CREATE DATABASE cannot run in a transaction:
  // one statement per call for those).
  void sql(const std::string& statements, const std::string& database = "postgres") const {
    PGconn* c = PQconnectdb(url(database).c_str());
    if (PQstatus(c) != CONNECTION_OK) {
      const std::string msg = PQerrorMessage(c);
      PQfinish(c);
      throw std::runtime_error("connect " + url(database) + ": " + msg);
    }
    PQsetNoticeProcessor(
        c, [](void*, const char*) {}, nullptr);
    PGresult* r = PQexec(c, statements.c_str());
    const auto status = PQresultStatus(r);
    const std::string msg = PQresultErrorMessage(r);
    PQclear(r);
    PQfinish(c);
    if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK)
      throw std::runtime_error(statements + ": " + msg);
  }
  // One integer the query returns (first row, first column).
  long long scalar(const std::string& query, const std::string& database) const {
    PGconn* c = PQconnectdb(url(database).c_str());
    PGresult* r = PQexec(c, query.c_str());
    const bool ok = PQresultStatus(r) == PGRES_TUPLES_OK && PQntuples(r) == 1;
    const long long v = ok ? std::atoll(PQgetvalue(r, 0, 0)) : -1;
    const std::string msg = PQresultErrorMessage(r);
    PQclear(r);
    PQfinish(c);
    if (!ok) throw std::runtime_error(query + ": " + msg);
    return v;
  }
  void create_database(const std::string& name) const { sql("CREATE DATABASE " + name); }
  void drop_database(const std::string& name) const {
    sql("DROP DATABASE IF EXISTS " + name + " WITH (FORCE)");
  }

 private:
  static std::string quoted(const std::string& s) {
    std::string q = "'";
    for (char ch : s) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
    return q + "'";
  }
  std::string as_postgres(const std::string& cmd) const {
    return as_root_ ? "runuser -u postgres -- " + cmd : cmd;
  }
  static int shell(const std::string& cmd) { return std::system(cmd.c_str()); }
  static std::string read(const std::filesystem::path& p) {
    std::ifstream f(p);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  }
  static std::string find_bin() {
    if (const char* env = std::getenv("HBAKE_PG_BIN")) return env;
    std::string best;
    int best_version = 0;
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator("/usr/lib/postgresql", ec)) {
      const int v = std::atoi(e.path().filename().c_str());
      if (v > best_version && std::filesystem::exists(e.path() / "bin" / "initdb")) {
        best_version = v;
        best = (e.path() / "bin").string();
      }
    }
    if (best.empty())
      throw std::runtime_error(
          "no PostgreSQL server under /usr/lib/postgresql (bash deploy/install-deps.sh installs "
          "it) and HBAKE_PG_BIN is not set");
    return best;
  }
  // A port the kernel just handed out (bound to 0 and released): free unless taken in between,
  // which the start's retry covers.
  static int free_port() {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    ::close(fd);
    return ntohs(a.sin_port);
  }

  std::string bin_;
  std::filesystem::path dir_;
  bool as_root_ = false;
  int port_ = 0;
};

}  // namespace hbake::testing
