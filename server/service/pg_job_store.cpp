#include "service/pg_job_store.hpp"

#include <libpq-fe.h>
#include <poll.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iterator>

#include "common/error.hpp"
#include "service/auth.hpp"
#include "service/store_rows.hpp"

namespace hbake::service {

using Param = PgJobStore::Param;

// A statement's result, cleared at the end of its scope.
class PgJobStore::Result {
 public:
  explicit Result(PGresult* r) : r_(r) {}
  ~Result() { PQclear(r_); }
  Result(Result&& o) noexcept : r_(o.r_) { o.r_ = nullptr; }
  Result(const Result&) = delete;
  Result& operator=(const Result&) = delete;
  Result& operator=(Result&&) = delete;

  int rows() const { return PQntuples(r_); }
  // Rows an INSERT, UPDATE or DELETE changed.
  int affected() const { return std::atoi(PQcmdTuples(r_)); }

  // One row, as store_rows::read_raw reads it.
  struct Row {
    const PGresult* r;
    int row;
    std::string text(int col) const {
      return PQgetisnull(r, row, col) ? std::string() : std::string(PQgetvalue(r, row, col));
    }
    std::int64_t integer(int col) const {
      return std::strtoll(PQgetvalue(r, row, col), nullptr, 10);
    }
    double real(int col) const { return std::strtod(PQgetvalue(r, row, col), nullptr); }
  };
  Row row(int i) const { return Row{r_, i}; }
  PGresult* get() const { return r_; }

 private:
  PGresult* r_;
};

namespace {

using store_rows::kColumns;
using store_rows::RawRow;
using store_rows::read_raw;
using store_rows::read_row;
using Result = PgJobStore::Result;

// SQLSTATE class 53 (insufficient resources: disk full, out of memory) is insufficient_storage,
// so a submission answers 507; the rest io.
ErrorCode code_of(const PGresult* r) {
  const char* state = r ? PQresultErrorField(r, PG_DIAG_SQLSTATE) : nullptr;
  return state && state[0] == '5' && state[1] == '3' ? ErrorCode::insufficient_storage
                                                     : ErrorCode::io;
}

// The first line of a statement, for messages.
std::string head(const std::string& sql) {
  return sql.size() > 60 ? sql.substr(0, 60) + "..." : sql;
}

std::string trimmed(const char* message) {
  std::string m = message ? message : "";
  while (!m.empty() && (m.back() == '\n' || m.back() == ' ')) m.pop_back();
  return m;
}

// One statement (PQexecParams, also without parameters), or, for `script`, the text as several
// statements when there are no parameters (PQexec: the migrations). `what` names the store in
// messages.
enum class Sql { statement, script };
Result run(PGconn* c, const std::string& sql, const std::vector<Param>& params = {},
           Sql kind = Sql::script, const char* what = "job store") {
  std::vector<const char*> values;
  values.reserve(params.size());
  for (const auto& p : params) values.push_back(p ? p->c_str() : nullptr);
  Result res(params.empty() && kind == Sql::script
                 ? PQexec(c, sql.c_str())
                 : PQexecParams(c, sql.c_str(), static_cast<int>(values.size()), nullptr,
                                values.data(), nullptr, nullptr, 0));
  const auto status = PQresultStatus(res.get());
  if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK)
    throw Error(code_of(res.get()),
                std::string(what) + ": " + head(sql) + ": " +
                    trimmed(res.get() ? PQresultErrorMessage(res.get()) : PQerrorMessage(c)));
  return res;
}

std::string num(std::int64_t v) {
  return std::to_string(v);
}
std::string num(int v) {
  return std::to_string(v);
}
std::string num(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "Infinity" : "-Infinity";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

// A connection to `url` with defaults for a studio network: give up connecting after 10 s, and
// notice a server that went silent mid-statement within about 25 s (TCP keepalives), instead of
// the system's hours. The URL's own settings win (they come later).
PGconn* connect(const std::string& url) {
  const char* keys[] = {
      "connect_timeout", "keepalives", "keepalives_idle", "keepalives_interval", "keepalives_count",
      "dbname",          nullptr};
  const char* values[] = {"10", "1", "10", "5", "3", url.c_str(), nullptr};
  return PQconnectdbParams(keys, values, /*expand_dbname=*/1);
}

// BEGIN ... COMMIT, rolled back if anything throws.
class Transaction {
 public:
  explicit Transaction(PGconn* c) : c_(c) { run(c_, "BEGIN"); }
  void commit() {
    run(c_, "COMMIT");
    done_ = true;
  }
  ~Transaction() {
    if (!done_ && PQstatus(c_) == CONNECTION_OK) PQclear(PQexec(c_, "ROLLBACK"));
  }
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;

 private:
  PGconn* c_;
  bool done_ = false;
};

// Every fenced update matches the job only while it runs under the caller's attempt ($1 the id,
// $2 the attempt).
constexpr const char* kFence = " WHERE id = $1 AND attempts = $2 AND state = 'running'";

// Migration i takes the schema from version i to i + 1. Times are ISO 8601 text compared
// byte-wise (COLLATE "C"), as the SQLite store compares them; JSON is kept as the text the
// daemon wrote.
constexpr const char* kMigrations[] = {
    // 1: the jobs and workers tables, as SQLite schema version 5 holds them.
    "CREATE TABLE jobs ("
    " seq BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,"
    " id TEXT NOT NULL UNIQUE, state TEXT NOT NULL, priority INTEGER NOT NULL,"
    " created_at TEXT COLLATE \"C\" NOT NULL,"
    " started_at TEXT COLLATE \"C\" NOT NULL DEFAULT '',"
    " finished_at TEXT COLLATE \"C\" NOT NULL DEFAULT '',"
    " spec TEXT NOT NULL, device_constraint TEXT NOT NULL, input TEXT NOT NULL,"
    " progress DOUBLE PRECISION NOT NULL DEFAULT 0, stage TEXT NOT NULL DEFAULT '',"
    " eta DOUBLE PRECISION NOT NULL DEFAULT -1, device TEXT NOT NULL DEFAULT '',"
    " attempts INTEGER NOT NULL DEFAULT 0, stages TEXT NOT NULL DEFAULT '[]',"
    " outputs TEXT NOT NULL DEFAULT '[]', error TEXT NOT NULL DEFAULT 'null',"
    " idem_key TEXT, request_hash TEXT NOT NULL DEFAULT '', owner TEXT NOT NULL DEFAULT '',"
    " tenant TEXT NOT NULL DEFAULT '', rev BIGINT NOT NULL DEFAULT 0,"
    " plan TEXT NOT NULL DEFAULT 'null',"
    // The worker ("host/pid") holding the claim, the attempts lost with their workers, and a
    // cancel asked of the running attempt.
    " worker TEXT NOT NULL DEFAULT '', lost TEXT NOT NULL DEFAULT '[]',"
    " cancel_requested INTEGER NOT NULL DEFAULT 0);"
    // Leases: a worker's claims hold while its heartbeat (the database's clock) is fresh.
    "CREATE TABLE workers (id TEXT PRIMARY KEY, info TEXT NOT NULL,"
    " started_at TEXT COLLATE \"C\" NOT NULL, heartbeat_at TIMESTAMPTZ NOT NULL DEFAULT now());"
    "CREATE INDEX jobs_running ON jobs (worker) WHERE state = 'running';"
    // NULL keys never collide: only jobs with an Idempotency-Key are unique per tenant.
    "CREATE UNIQUE INDEX jobs_idem_tenant ON jobs (tenant, idem_key);"
    // The claim's scan: only queued rows, in claim order.
    "CREATE INDEX jobs_queue ON jobs (priority DESC, seq) WHERE state = 'queued';"
    "CREATE INDEX jobs_state ON jobs (state, seq);"
    "CREATE INDEX jobs_finished ON jobs (finished_at);"
    // The farm's tokens (auth.hpp), made here under the migration's lock: daemons starting
    // together on a fresh database would otherwise race to create it.
    "CREATE TABLE IF NOT EXISTS tokens ("
    " hash TEXT PRIMARY KEY, name TEXT NOT NULL, tenant TEXT NOT NULL, scope TEXT NOT NULL,"
    " created_at TEXT NOT NULL, revoked_at TEXT NOT NULL DEFAULT '');"
    "CREATE UNIQUE INDEX IF NOT EXISTS tokens_valid_name ON tokens(name) WHERE revoked_at = ''",
    // (Part of 1.) Every change of a job is announced to the farm's daemons (watch()).
};
constexpr const char* kNotifyTrigger =
    "CREATE FUNCTION hbake_job_changed() RETURNS trigger LANGUAGE plpgsql AS $$"
    " BEGIN PERFORM pg_notify('hbake_jobs', NEW.id); RETURN NULL; END $$;"
    "CREATE TRIGGER jobs_changed AFTER INSERT OR UPDATE ON jobs FOR EACH ROW"
    " EXECUTE FUNCTION hbake_job_changed()";
static_assert(std::size(kMigrations) == PgJobStore::kSchemaVersion);

// Any number: the advisory lock every opening daemon takes while it reads and migrates the schema.
constexpr const char* kMigrationLock = "SELECT pg_advisory_xact_lock(7368227465)";

void migrate(PGconn* c, const std::string& where) {
  Transaction tx(c);
  run(c, kMigrationLock);
  run(c, "CREATE TABLE IF NOT EXISTS hbake_schema (version INTEGER NOT NULL)");
  const Result r = run(c, "SELECT version FROM hbake_schema");
  const int version = r.rows() == 0 ? 0 : static_cast<int>(r.row(0).integer(0));
  if (version > PgJobStore::kSchemaVersion)
    throw Error(ErrorCode::io, "job store: " + where + " has schema version " +
                                   std::to_string(version) + "; this hbaked reads up to " +
                                   std::to_string(PgJobStore::kSchemaVersion));
  for (int v = version; v < PgJobStore::kSchemaVersion; ++v) {
    run(c, kMigrations[v]);
    if (v == 0) run(c, kNotifyTrigger);
  }
  if (r.rows() == 0)
    run(c, "INSERT INTO hbake_schema (version) VALUES ($1)", {num(PgJobStore::kSchemaVersion)});
  else if (version != PgJobStore::kSchemaVersion)
    run(c, "UPDATE hbake_schema SET version = $1", {num(PgJobStore::kSchemaVersion)});
  tx.commit();
}

// The record's own columns, $1..$8 then $20, $21 (as the SQLite store numbers them).
std::vector<Param> record_params(const JobRecord& job) {
  std::vector<Param> p(21);
  p[0] = job.id;
  p[1] = num(job.priority);
  p[2] = job.created_at;
  p[3] = job.spec.dump();
  p[4] = job.device_constraint;
  p[5] = job.input.dump();
  // Without a key, idem_key stays NULL: NULLs never collide in the unique index.
  if (!job.idempotency_key.empty()) p[6] = job.idempotency_key;
  p[7] = job.request_hash;
  p[19] = job.tenant;
  p[20] = job.plan.dump();
  return p;
}

std::string select_where(const char* condition) {
  return std::string("SELECT ") + kColumns + " FROM jobs WHERE " + condition;
}

}  // namespace

namespace {

class PgTokenTable final : public TokenTable {
 public:
  explicit PgTokenTable(const std::string& url) : conn_(connect(url)) {
    if (PQstatus(conn_) != CONNECTION_OK) {
      const std::string msg = trimmed(PQerrorMessage(conn_));
      PQfinish(conn_);
      throw Error(ErrorCode::io, "token store: cannot connect to the job store's database: " + msg);
    }
    PQsetNoticeProcessor(
        conn_, [](void*, const char*) {}, nullptr);
    try {
      migrate(conn_, "the job store's database");  // the token table is part of its schema
    } catch (...) {
      PQfinish(conn_);
      throw;
    }
  }
  ~PgTokenTable() override { PQfinish(conn_); }
  PgTokenTable(const PgTokenTable&) = delete;
  PgTokenTable& operator=(const PgTokenTable&) = delete;

  std::vector<Row> run(const std::string& sql, const std::vector<std::string>& params) override {
    std::string numbered;  // '?' -> $1, $2, ... (the statements hold no '?' in literals)
    int n = 0;
    for (const char ch : sql)
      numbered += ch == '?' ? "$" + std::to_string(++n) : std::string(1, ch);
    std::lock_guard lock(mutex_);
    if (PQstatus(conn_) != CONNECTION_OK) PQreset(conn_);
    std::vector<Param> p(params.begin(), params.end());
    const Result r = service::run(conn_, numbered, p, Sql::statement, "token store");
    std::vector<Row> rows;
    for (int i = 0; i < r.rows(); ++i) {
      Row row;
      for (int c = 0; c < PQnfields(r.get()); ++c) row.push_back(r.row(i).text(c));
      rows.push_back(std::move(row));
    }
    return rows;
  }

 private:
  PGconn* conn_;
  std::mutex mutex_;
};

}  // namespace

std::unique_ptr<TokenTable> open_pg_token_table(const std::string& url) {
  return std::make_unique<PgTokenTable>(url);
}

bool is_postgres_url(const std::string& store) {
  return store.rfind("postgresql://", 0) == 0 || store.rfind("postgres://", 0) == 0;
}

std::string PgJobStore::where() const {
  std::string u = url_;
  // postgresql://user:password@host/...: hide the password.
  if (const auto scheme = u.find("://"); scheme != std::string::npos)
    if (const auto at = u.find('@', scheme + 3); at != std::string::npos)
      if (const auto colon = u.find(':', scheme + 3); colon != std::string::npos && colon < at)
        u.replace(colon + 1, at - colon - 1, "***");
  if (const auto pw = u.find("password="); pw != std::string::npos)
    u.replace(pw + 9,
              u.find('&', pw) == std::string::npos ? std::string::npos : u.find('&', pw) - pw - 9,
              "***");
  return "'" + u + "'";
}

template <class F>
auto PgJobStore::locked(F f) {
  std::lock_guard lock(mutex_);
  try {
    if (PQstatus(conn_) != CONNECTION_OK) {
      PQreset(conn_);
      if (PQstatus(conn_) != CONNECTION_OK)
        throw Error(ErrorCode::io,
                    "job store: cannot reach " + where() + ": " + trimmed(PQerrorMessage(conn_)));
    }
    return f();
  } catch (const Error& e) {
    errors_.remember(e.what());
    throw;
  }
}

PgJobStore::PgJobStore(const std::string& url) : url_(url) {
  conn_ = connect(url);
  if (!conn_ || PQstatus(conn_) != CONNECTION_OK) {
    const std::string msg = conn_ ? trimmed(PQerrorMessage(conn_)) : "out of memory";
    PQfinish(conn_);
    throw Error(ErrorCode::io, "job store: cannot connect to " + where() + ": " + msg);
  }
  // NOTICEs (CREATE ... IF NOT EXISTS) are not the daemon's output.
  PQsetNoticeProcessor(
      conn_, [](void*, const char*) {}, nullptr);
  try {
    migrate(conn_, where());
  } catch (...) {
    PQfinish(conn_);
    throw;
  }
}

PgJobStore::~PgJobStore() {
  unwatch();
  PQfinish(conn_);
}

void PgJobStore::unwatch() {
  stop_watch_ = true;
  if (watcher_.joinable()) watcher_.join();
}

void PgJobStore::watch(std::function<void(const std::string& id)> on_change) {
  if (watcher_.joinable()) return;
  watcher_ = std::thread([this, on_change = std::move(on_change)] {
    PGconn* c = nullptr;
    while (!stop_watch_) {
      if (!c || PQstatus(c) != CONNECTION_OK) {
        PQfinish(c);
        c = connect(url_);
        PGresult* r = PQstatus(c) == CONNECTION_OK ? PQexec(c, "LISTEN hbake_jobs") : nullptr;
        const bool listening = r && PQresultStatus(r) == PGRES_COMMAND_OK;
        PQclear(r);
        if (!listening) {
          std::this_thread::sleep_for(std::chrono::seconds(1));  // the server is away: retry
          continue;
        }
      }
      pollfd fd{PQsocket(c), POLLIN, 0};
      if (::poll(&fd, 1, 250) > 0 && !PQconsumeInput(c)) continue;  // broken: reconnect
      while (PGnotify* n = PQnotifies(c)) {
        const std::string id = n->extra ? n->extra : "";
        PQfreemem(n);
        try {
          if (!id.empty()) on_change(id);
        } catch (const std::exception& e) {
          std::fprintf(stderr, "hbaked: job store watch: %s\n", e.what());
        }
      }
    }
    PQfinish(c);
  });
}

JobRecord PgJobStore::insert_or_get(JobRecord job) {
  return locked([&] {
    Transaction tx(conn_);
    std::vector<Param> p = record_params(job);
    p.resize(8);
    p.push_back(job.tenant);
    p.push_back(job.plan.dump());
    const Result ins = run(conn_,
                           "INSERT INTO jobs (id, state, priority, created_at, spec,"
                           " device_constraint, input, idem_key, request_hash, tenant, plan)"
                           " VALUES ($1, 'queued', $2, $3, $4, $5, $6, $7, $8, $9, $10)"
                           " ON CONFLICT (tenant, idem_key) DO NOTHING RETURNING seq",
                           p);
    if (ins.rows() == 0) {  // a job of this tenant holds the key
      const Result q = run(conn_, select_where("idem_key = $1 AND tenant = $2"),
                           {job.idempotency_key, job.tenant});
      if (q.rows() == 0)
        throw Error(ErrorCode::io, "job store: the job holding Idempotency-Key '" +
                                       job.idempotency_key + "' vanished during the insert");
      JobRecord existing = read_row(q.row(0));
      tx.commit();
      return existing;
    }
    job.seq = ins.row(0).integer(0);
    job.state = JobState::queued;
    tx.commit();
    return job;
  });
}

std::optional<JobRecord> PgJobStore::get(const std::string& id) {
  auto row = locked([&]() -> std::optional<RawRow> {
    const Result q = run(conn_, select_where("id = $1"), {id});
    if (q.rows() == 0) return std::nullopt;
    return read_raw(q.row(0));
  });
  if (!row) return std::nullopt;
  return std::move(*row).parse();
}

std::optional<JobRevision> PgJobStore::revision(const std::string& id) {
  return locked([&]() -> std::optional<JobRevision> {
    const Result q = run(conn_, "SELECT seq, rev, tenant FROM jobs WHERE id = $1", {id});
    if (q.rows() == 0) return std::nullopt;
    const auto r = q.row(0);
    return JobRevision{r.integer(0), r.integer(1), r.text(2)};
  });
}

std::optional<JobRecord> PgJobStore::find_by_idempotency_key(const std::string& key,
                                                             const std::string& tenant) {
  auto row = locked([&]() -> std::optional<RawRow> {
    const Result q = run(conn_, select_where("idem_key = $1 AND tenant = $2"), {key, tenant});
    if (q.rows() == 0) return std::nullopt;
    return read_raw(q.row(0));
  });
  if (!row) return std::nullopt;
  return std::move(*row).parse();
}

std::vector<JobRecord> PgJobStore::list(std::optional<JobState> state, int limit,
                                        std::int64_t before_seq,
                                        const std::optional<std::string>& tenant) {
  auto rows = locked([&] {
    const Result q = run(conn_,
                         select_where("($1 = '' OR state = $1) AND ($2::bigint = 0 OR seq < $2)"
                                      " AND ($4::int = 0 OR tenant = $5)"
                                      " ORDER BY seq DESC LIMIT $3"),
                         {state ? std::string(state_name(*state)) : std::string(), num(before_seq),
                          num(limit), num(tenant ? 1 : 0), tenant.value_or("")});
    std::vector<RawRow> rows;
    rows.reserve(static_cast<std::size_t>(q.rows()));
    for (int i = 0; i < q.rows(); ++i) rows.push_back(read_raw(q.row(i)));
    return rows;
  });
  return store_rows::parse_all(std::move(rows));
}

std::optional<JobRecord> PgJobStore::claim_next(const std::string& owner,
                                                const std::string& device_id,
                                                const std::string& device_kind) {
  return locked([&]() -> std::optional<JobRecord> {
    // The first queued row no other transaction holds: a second daemon claiming at the same time
    // skips it and takes the next, rather than waiting or claiming it twice.
    const Result q = run(
        conn_,
        std::string("UPDATE jobs SET rev = rev + 1, state = 'running', device = $1, owner = $2,"
                    " attempts = attempts + 1, started_at = $3, progress = 0, stage = '', eta = -1,"
                    " worker = $5, cancel_requested = 0"
                    " WHERE state = 'queued' AND seq = (SELECT seq FROM jobs WHERE state = 'queued'"
                    " AND device_constraint IN ('any', $1, $4, $6) ORDER BY priority DESC, seq"
                    " LIMIT 1 FOR UPDATE SKIP LOCKED) RETURNING ") +
            kColumns,
        {device_id, owner, utc_now(), device_kind, worker_of(owner),
         qualified_device(owner, device_id)});
    if (q.rows() == 0) return std::nullopt;
    return read_row(q.row(0));
  });
}

ProgressAck PgJobStore::update_progress(const std::string& id, int attempt, double fraction,
                                        const std::string& stage, double eta_seconds) {
  return locked([&] {
    const Result q =
        run(conn_,
            std::string("UPDATE jobs SET rev = rev + 1, progress = $3, stage = $4, eta = $5") +
                kFence + " RETURNING cancel_requested",
            {id, num(attempt), num(fraction), stage, num(eta_seconds)});
    return q.rows() == 1 ? ProgressAck{true, q.row(0).integer(0) != 0} : ProgressAck{};
  });
}

bool PgJobStore::request_cancel(const std::string& id) {
  return locked([&] {
    return run(conn_,
               "UPDATE jobs SET rev = rev + 1, cancel_requested = 1 WHERE id = $1 AND"
               " state = 'running'",
               {id})
               .affected() == 1;
  });
}

bool PgJobStore::finish(const std::string& id, int attempt, JobState state,
                        const nlohmann::json& stages, const nlohmann::json& outputs,
                        const nlohmann::json& error) {
  if (!is_final(state))
    throw Error(ErrorCode::internal,
                std::string("job store: finish() wants a final state, not ") + state_name(state));
  return locked([&] {
    const bool succeeded = state == JobState::succeeded;
    return run(conn_,
               std::string("UPDATE jobs SET rev = rev + 1, state = $3, finished_at = $4,"
                           " stages = $5, outputs = $6, error = $7, eta = -1") +
                   (succeeded ? ", progress = 1, stage = 'done'" : "") + kFence,
               // A job that did not succeed has no outputs, whatever it wrote before it stopped.
               {id, num(attempt), std::string(state_name(state)), utc_now(), stages.dump(),
                succeeded ? outputs.dump() : std::string("[]"), error.dump()})
               .affected() == 1;
  });
}

bool PgJobStore::requeue(const std::string& id, int attempt) {
  return locked([&] {
    return run(conn_,
               std::string("UPDATE jobs SET rev = rev + 1, state = 'queued', owner = '',"
                           " worker = '', progress = 0, stage = '', eta = -1") +
                   kFence,
               {id, num(attempt)})
               .affected() == 1;
  });
}

void PgJobStore::heartbeat(const std::string& worker, const nlohmann::json& info) {
  locked([&] {
    run(conn_,
        "INSERT INTO workers (id, info, started_at) VALUES ($1, $2, $3) ON CONFLICT (id) DO"
        " UPDATE SET info = EXCLUDED.info, heartbeat_at = now()",
        {worker, info.dump(), utc_now()});
  });
}

void PgJobStore::retire_worker(const std::string& worker) {
  locked([&] { run(conn_, "DELETE FROM workers WHERE id = $1", {worker}); });
}

int PgJobStore::forget_workers(std::chrono::milliseconds silent_for) {
  return locked([&] {
    const Result r = run(conn_,
                         "DELETE FROM workers WHERE heartbeat_at < now() - $1 * interval"
                         " '1 millisecond'",
                         {num(static_cast<std::int64_t>(silent_for.count()))});
    return std::atoi(PQcmdTuples(r.get()));
  });
}

std::vector<WorkerRecord> PgJobStore::workers(std::chrono::milliseconds fresh) {
  return locked([&] {
    const Result q = run(conn_,
                         "SELECT id, info, started_at, EXTRACT(EPOCH FROM now() - heartbeat_at)"
                         " FROM workers WHERE heartbeat_at > now() - $1 * interval '1 millisecond'"
                         " ORDER BY started_at, id",
                         {num(static_cast<std::int64_t>(fresh.count()))});
    std::vector<WorkerRecord> out;
    for (int i = 0; i < q.rows(); ++i) {
      const auto r = q.row(i);
      out.push_back({r.text(0), nlohmann::json::parse(r.text(1)), r.text(2), r.real(3)});
    }
    return out;
  });
}

std::vector<LostJob> PgJobStore::requeue_lost(std::chrono::milliseconds lease, int max_attempts) {
  return locked([&] {
    Transaction tx(conn_);
    // Rows another daemon's reaper holds are skipped: it is ending those attempts.
    const Result q = run(conn_,
                         "SELECT j.id, j.attempts, j.worker, j.lost FROM jobs j WHERE"
                         " j.state = 'running' AND NOT EXISTS (SELECT 1 FROM workers w WHERE"
                         " w.id = j.worker AND w.heartbeat_at > now() - $1 * interval"
                         " '1 millisecond') FOR UPDATE OF j SKIP LOCKED",
                         {num(static_cast<std::int64_t>(lease.count()))});
    std::vector<LostJob> out;
    for (int i = 0; i < q.rows(); ++i) {
      const auto r = q.row(i);
      const std::string id = r.text(0), worker = r.text(2);
      const int attempt = static_cast<int>(r.integer(1));
      const auto lost = with_lost_attempt(nlohmann::json::parse(r.text(3)), attempt, worker);
      const bool fail = static_cast<int>(lost.size()) >= max_attempts;
      const int changed =
          fail ? run(conn_,
                     std::string("UPDATE jobs SET rev = rev + 1, state = 'failed',"
                                 " finished_at = $3, error = $4, outputs = '[]', eta = -1,"
                                 " lost = $5") +
                         kFence,
                     {id, num(attempt), utc_now(), worker_lost_error(lost, max_attempts).dump(),
                      lost.dump()})
                     .affected()
               : run(conn_,
                     std::string("UPDATE jobs SET rev = rev + 1, state = 'queued', owner = '',"
                                 " worker = '', progress = 0, stage = '', eta = -1, lost = $3") +
                         kFence,
                     {id, num(attempt), lost.dump()})
                     .affected();
      if (changed == 1)
        out.push_back({id, attempt, worker, fail ? JobState::failed : JobState::queued});
    }
    tx.commit();
    return out;
  });
}

std::optional<JobRecord> PgJobStore::cancel_queued(const std::string& id) {
  auto row = locked([&]() -> std::optional<RawRow> {
    run(conn_,
        "UPDATE jobs SET rev = rev + 1, state = 'canceled', finished_at = $2 WHERE id = $1 AND"
        " state = 'queued'",
        {id, utc_now()});
    const Result q = run(conn_, select_where("id = $1"), {id});
    if (q.rows() == 0) return std::nullopt;
    return read_raw(q.row(0));
  });
  if (!row) return std::nullopt;
  return std::move(*row).parse();
}

std::map<JobState, std::int64_t> PgJobStore::counts() {
  return locked([&] {
    auto out = store_rows::zero_counts();
    const Result q = run(conn_, "SELECT state, COUNT(*) FROM jobs GROUP BY state");
    for (int i = 0; i < q.rows(); ++i)
      if (auto st = parse_state(q.row(i).text(0))) out[*st] = q.row(i).integer(1);
    return out;
  });
}

std::int64_t PgJobStore::count(JobState state, const std::optional<std::string>& tenant) {
  return locked([&] {
    return run(conn_, "SELECT COUNT(*) FROM jobs WHERE state = $1 AND ($2::int = 0 OR tenant = $3)",
               {std::string(state_name(state)), num(tenant ? 1 : 0), tenant.value_or("")})
        .row(0)
        .integer(0);
  });
}

void PgJobStore::restore(const JobRecord& job) {
  locked([&] {
    std::vector<Param> p = record_params(job);
    p[8] = std::string(state_name(job.state));
    p[9] = job.started_at;
    p[10] = job.finished_at;
    p[11] = num(job.progress);
    p[12] = job.stage;
    p[13] = job.device;
    p[14] = num(job.attempts);
    p[15] = job.stages.dump();
    p[16] = job.outputs.dump();
    p[17] = job.error.dump();
    p[18] = job.owner;
    run(conn_,
        "INSERT INTO jobs (id, state, priority, created_at, spec, device_constraint,"
        " input, idem_key, request_hash, started_at, finished_at, progress, stage,"
        " device, attempts, stages, outputs, error, owner, tenant, plan)"
        " VALUES ($1, $9, $2, $3, $4, $5, $6, $7, $8, $10, $11, $12, $13, $14, $15, $16, $17,"
        " $18, $19, $20, $21)",
        p);
  });
}

bool PgJobStore::remove(const std::string& id) {
  return locked([&] {
    return run(conn_,
               "DELETE FROM jobs WHERE id = $1 AND state IN ('succeeded', 'failed', 'canceled')",
               {id})
               .affected() == 1;
  });
}

std::vector<std::string> PgJobStore::list_finished_before(const std::string& cutoff, int limit) {
  return locked([&] {
    const Result q = run(conn_,
                         "SELECT id FROM jobs WHERE state IN ('succeeded', 'failed', 'canceled')"
                         " AND finished_at < $1 ORDER BY finished_at LIMIT $2",
                         {cutoff, num(limit)});
    std::vector<std::string> ids;
    for (int i = 0; i < q.rows(); ++i) ids.push_back(q.row(i).text(0));
    return ids;
  });
}

std::string PgJobStore::health() {
  try {
    locked([&] { run(conn_, "SELECT 1 FROM jobs LIMIT 1"); });
  } catch (const Error& e) {
    return e.what();
  }
  std::lock_guard lock(mutex_);
  return errors_.recent(kErrorMemory);
}

}  // namespace hbake::service
