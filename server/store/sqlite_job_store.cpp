#include "store/sqlite_job_store.hpp"

#include <iterator>

#include "common/error.hpp"
#include "store/sqlite_db.hpp"
#include "store/store_rows.hpp"

namespace hbake::store {
namespace {

using rows::kColumns;
using rows::RawRow;
using rows::read_raw;
using rows::read_row;

using Statement = SqliteStatement;
using Transaction = SqliteTransaction;

// Every fenced update matches the job only while it runs under the caller's attempt.
constexpr const char* kFence = " WHERE id = ? AND attempts = ? AND state = 'running'";

int user_version(SqliteDb& db) {
  Statement q(db, Prepare::once, "PRAGMA user_version");
  q.step();
  return static_cast<int>(q.integer(0));
}

// Version 0: the first release's table, exactly as it created it (a fresh database starts here
// and takes every migration, so old and new databases end in the same schema).
constexpr const char* kCreateVersion0 =
    "CREATE TABLE IF NOT EXISTS jobs ("
    " seq INTEGER PRIMARY KEY AUTOINCREMENT,"
    " id TEXT NOT NULL UNIQUE, state TEXT NOT NULL, priority INTEGER NOT NULL,"
    " created_at TEXT NOT NULL, started_at TEXT NOT NULL DEFAULT '',"
    " finished_at TEXT NOT NULL DEFAULT '', spec TEXT NOT NULL,"
    " device_constraint TEXT NOT NULL, input TEXT NOT NULL,"
    " progress REAL NOT NULL DEFAULT 0, stage TEXT NOT NULL DEFAULT '',"
    " eta REAL NOT NULL DEFAULT -1, device TEXT NOT NULL DEFAULT '',"
    " attempts INTEGER NOT NULL DEFAULT 0, stages TEXT NOT NULL DEFAULT '[]',"
    " outputs TEXT NOT NULL DEFAULT '[]', error TEXT NOT NULL DEFAULT 'null',"
    " idem_key TEXT, request_hash TEXT NOT NULL DEFAULT '')";

// Migration i takes the schema from version i to i + 1.
constexpr const char* kMigrations[] = {
    // 1: the worker identity holding (or last holding) the claim.
    "ALTER TABLE jobs ADD COLUMN owner TEXT NOT NULL DEFAULT ''",
    // 2: the submitting tenant; an Idempotency-Key is unique within its tenant only.
    "ALTER TABLE jobs ADD COLUMN tenant TEXT NOT NULL DEFAULT '';"
    "DROP INDEX IF EXISTS jobs_idem;"
    "CREATE UNIQUE INDEX jobs_idem_tenant ON jobs(tenant, idem_key)",
    // 3: bumped by every change to the row, so a reader can tell a record it has already seen.
    "ALTER TABLE jobs ADD COLUMN rev INTEGER NOT NULL DEFAULT 0",
    // 4: the plan the planner explained at submission.
    "ALTER TABLE jobs ADD COLUMN plan TEXT NOT NULL DEFAULT 'null'",
    // 5: leases: the worker holding the claim, the attempts lost with their workers, a cancel
    // asked of the running attempt, and the workers' heartbeats (milliseconds since the epoch).
    "ALTER TABLE jobs ADD COLUMN worker TEXT NOT NULL DEFAULT '';"
    "ALTER TABLE jobs ADD COLUMN lost TEXT NOT NULL DEFAULT '[]';"
    "ALTER TABLE jobs ADD COLUMN cancel_requested INTEGER NOT NULL DEFAULT 0;"
    "CREATE TABLE workers (id TEXT PRIMARY KEY, info TEXT NOT NULL, started_at TEXT NOT NULL,"
    " heartbeat_ms INTEGER NOT NULL)",
    // 6: `plan` holds the typed plan a worker runs (bake/plan_json.hpp), no longer the explained
    // one; older rows' plans are dropped and planned again from their spec (load_typed_job).
    "UPDATE jobs SET plan = 'null'",
    // 7: the job's warnings (a JSON array of sentences), set at submission.
    "ALTER TABLE jobs ADD COLUMN warnings TEXT NOT NULL DEFAULT '[]'",
    // 8: the URL told when the job ends ('' for none), set at submission.
    "ALTER TABLE jobs ADD COLUMN notify TEXT NOT NULL DEFAULT ''",
};
static_assert(std::size(kMigrations) == SqliteJobStore::kSchemaVersion);

// One transaction, so a second daemon opening the same file at once waits and then sees the
// migrated version instead of migrating twice.
void migrate(SqliteDb& db, const std::string& path) {
  Transaction tx(db);
  const int version = user_version(db);
  if (version > SqliteJobStore::kSchemaVersion)
    throw Error(ErrorCode::io, "job store: '" + path + "' has schema version " +
                                   std::to_string(version) + "; this hbaked reads up to " +
                                   std::to_string(SqliteJobStore::kSchemaVersion));
  if (version == 0) {  // the first release's schema, or none yet
    db.exec(kCreateVersion0);
    db.exec("CREATE UNIQUE INDEX IF NOT EXISTS jobs_idem ON jobs(idem_key)");
  }
  db.exec("CREATE INDEX IF NOT EXISTS jobs_queue ON jobs(state, priority DESC, seq)");
  for (int v = version; v < SqliteJobStore::kSchemaVersion; ++v) db.exec(kMigrations[v]);
  if (version != SqliteJobStore::kSchemaVersion)
    db.exec(("PRAGMA user_version = " + std::to_string(SqliteJobStore::kSchemaVersion)).c_str());
  tx.commit();
}

// PRAGMA quick_check: "ok", or the problems it found (or the error it stopped at).
void check_integrity(SqliteDb& db, const std::string& path) {
  std::string problems;
  try {
    Statement q(db, Prepare::once, "PRAGMA quick_check(5)");
    while (q.step())
      if (const std::string row = q.text(0); row != "ok")
        problems += (problems.empty() ? "" : "; ") + row;
  } catch (const Error& e) {
    problems = e.what();
  }
  if (!problems.empty())
    throw Error(ErrorCode::io, "job store: '" + path + "' is damaged (quick_check: " + problems +
                                   "); move it aside and rebuild it from the job folders with "
                                   "`hbaked store recover`");
}

void bind_record(Statement& ins, const JobRecord& job) {
  ins.bind(1, job.id).bind(2, job.priority).bind(3, job.created_at).bind(4, rows::spec_text(job));
  ins.bind(5, job.device_constraint).bind(6, job.input.dump());
  // Without a key, idem_key stays NULL: NULLs never collide in the unique index.
  if (!job.idempotency_key.empty()) ins.bind(7, job.idempotency_key);
  ins.bind(8, job.request_hash).bind(20, job.tenant).bind(21, rows::plan_text(job));
  ins.bind(22, job.warnings.dump()).bind(23, job.notify);
}

}  // namespace

template <class F>
auto SqliteJobStore::locked(F f) {
  std::lock_guard lock(mutex_);
  try {
    return f();
  } catch (const Error& e) {
    errors_.remember(e.what());
    throw;
  }
}

SqliteJobStore::SqliteJobStore(const std::string& path) : db_(path, "job store") {
  db_.exec("PRAGMA journal_mode=WAL");
  db_.exec("PRAGMA synchronous=FULL");
  check_integrity(db_, path);
  migrate(db_, path);
}

SqliteJobStore::~SqliteJobStore() = default;

JobRecord SqliteJobStore::insert_or_get(JobRecord job) {
  return locked([&] {
    Transaction tx(db_);
    if (!job.idempotency_key.empty()) {
      Statement q(
          db_, Prepare::reuse,
          (std::string("SELECT ") + kColumns + " FROM jobs WHERE idem_key = ? AND tenant = ?"));
      q.bind(1, job.idempotency_key).bind(2, job.tenant);
      if (q.step()) return read_row(q);
    }
    Statement ins(db_, Prepare::reuse,
                  "INSERT INTO jobs (id, state, priority, created_at, spec, device_constraint, "
                  "input, idem_key, request_hash, tenant, plan, warnings, notify)"
                  " VALUES (?1, 'queued', ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?20, ?21, ?22, ?23)");
    bind_record(ins, job);
    ins.step();
    job.seq = db_.last_insert_rowid();
    job.state = JobState::queued;
    tx.commit();
    return job;
  });
}

std::optional<JobRecord> SqliteJobStore::get(const std::string& id) {
  auto row = locked([&]() -> std::optional<RawRow> {
    Statement q(db_, Prepare::reuse,
                (std::string("SELECT ") + kColumns + " FROM jobs WHERE id = ?"));
    q.bind(1, id);
    if (!q.step()) return std::nullopt;
    return read_raw(q);
  });
  if (!row) return std::nullopt;
  return std::move(*row).parse();
}

std::optional<JobRecord> SqliteJobStore::get_locked(const std::string& id) {
  Statement q(db_, Prepare::reuse, (std::string("SELECT ") + kColumns + " FROM jobs WHERE id = ?"));
  q.bind(1, id);
  if (!q.step()) return std::nullopt;
  return read_row(q);
}

std::optional<JobRevision> SqliteJobStore::revision(const std::string& id) {
  return locked([&]() -> std::optional<JobRevision> {
    Statement q(db_, Prepare::reuse, "SELECT seq, rev, tenant FROM jobs WHERE id = ?");
    q.bind(1, id);
    if (!q.step()) return std::nullopt;
    return JobRevision{q.integer(0), q.integer(1), q.text(2)};
  });
}

std::optional<JobRecord> SqliteJobStore::find_by_idempotency_key(const std::string& key,
                                                                 const std::string& tenant) {
  auto row = locked([&]() -> std::optional<RawRow> {
    Statement q(
        db_, Prepare::reuse,
        (std::string("SELECT ") + kColumns + " FROM jobs WHERE idem_key = ? AND tenant = ?"));
    q.bind(1, key).bind(2, tenant);
    if (!q.step()) return std::nullopt;
    return read_raw(q);
  });
  if (!row) return std::nullopt;
  return std::move(*row).parse();
}

std::vector<JobRecord> SqliteJobStore::list(std::optional<JobState> state, int limit,
                                            std::int64_t before_seq,
                                            const std::optional<std::string>& tenant) {
  auto rows = locked([&] {
    const std::string sql = std::string("SELECT ") + kColumns +
                            " FROM jobs WHERE (?1 = '' OR state = ?1) AND (?2 = 0 OR seq < ?2)"
                            " AND (?4 = 0 OR tenant = ?5) ORDER BY seq DESC LIMIT ?3";
    Statement q(db_, Prepare::reuse, sql);
    q.bind(1, state ? std::string(state_name(*state)) : std::string())
        .bind(2, before_seq)
        .bind(3, limit)
        .bind(4, tenant ? 1 : 0)
        .bind(5, tenant.value_or(""));
    std::vector<RawRow> rows;
    while (q.step()) rows.push_back(read_raw(q));
    return rows;
  });
  return rows::parse_all(std::move(rows));
}

std::optional<JobRecord> SqliteJobStore::claim_next(const std::string& owner,
                                                    const std::string& device_id,
                                                    const std::string& device_kind) {
  return locked([&]() -> std::optional<JobRecord> {
    Transaction tx(db_);
    Statement q(db_, Prepare::reuse,
                (std::string("SELECT ") + kColumns +
                 " FROM jobs WHERE state = 'queued' AND device_constraint IN ('any', ?, ?, ?)"
                 " ORDER BY priority DESC, seq ASC LIMIT 1"));
    q.bind(1, device_id).bind(2, device_kind).bind(3, qualified_device(owner, device_id));
    if (!q.step()) return std::nullopt;
    JobRecord job = read_row(q);
    job.state = JobState::running;
    job.device = device_id;
    job.owner = owner;
    job.attempts += 1;
    job.started_at = utc_now();
    job.progress = 0.0;
    job.stage.clear();
    job.eta_seconds = -1;
    Statement up(
        db_, Prepare::reuse,
        "UPDATE jobs SET rev = rev + 1, state = 'running', device = ?, owner = ?, attempts = ?,"
        " started_at = ?, progress = 0, stage = '', eta = -1, worker = ?, cancel_requested = 0"
        " WHERE id = ?");
    up.bind(1, device_id).bind(2, owner).bind(3, job.attempts).bind(4, job.started_at);
    up.bind(5, worker_of(owner)).bind(6, job.id);
    up.step();
    tx.commit();
    return job;
  });
}

ProgressAck SqliteJobStore::update_progress(const std::string& id, int attempt, double fraction,
                                            const std::string& stage, double eta_seconds) {
  return locked([&] {
    Statement up(db_, Prepare::reuse,
                 (std::string("UPDATE jobs SET rev = rev + 1, progress = ?, stage = ?, eta = ?") +
                  kFence + " RETURNING cancel_requested"));
    up.bind(1, fraction).bind(2, stage).bind(3, eta_seconds).bind(4, id).bind(5, attempt);
    ProgressAck ack;
    if (up.step()) ack = {true, up.integer(0) != 0};
    while (up.step()) {
    }
    return ack;
  });
}

bool SqliteJobStore::request_cancel(const std::string& id) {
  return locked([&] {
    Statement up(db_, Prepare::reuse,
                 "UPDATE jobs SET rev = rev + 1, cancel_requested = 1 WHERE id = ? AND"
                 " state = 'running'");
    up.bind(1, id);
    up.step();
    return db_.changes() == 1;
  });
}

bool SqliteJobStore::finish(const std::string& id, int attempt, JobState state,
                            const nlohmann::json& stages, const nlohmann::json& outputs,
                            const nlohmann::json& error) {
  if (!is_final(state))
    throw Error(ErrorCode::internal,
                std::string("job store: finish() wants a final state, not ") + state_name(state));
  return locked([&] {
    const bool succeeded = state == JobState::succeeded;
    Statement up(
        db_, Prepare::reuse,
        (std::string("UPDATE jobs SET rev = rev + 1, state = ?, finished_at = ?, stages = ?,"
                     " outputs = ?, error = ?, eta = -1") +
         (succeeded ? ", progress = 1, stage = 'done'" : "") + kFence));
    up.bind(1, std::string(state_name(state))).bind(2, utc_now()).bind(3, stages.dump());
    // A job that did not succeed has no outputs, whatever it wrote before it stopped.
    up.bind(4, succeeded ? outputs.dump() : std::string("[]")).bind(5, error.dump());
    up.bind(6, id).bind(7, attempt);
    up.step();
    return db_.changes() == 1;
  });
}

bool SqliteJobStore::requeue(const std::string& id, int attempt) {
  return locked([&] {
    Statement up(
        db_, Prepare::reuse,
        (std::string("UPDATE jobs SET rev = rev + 1, state = 'queued', owner = '', worker = '',"
                     " progress = 0, stage = '', eta = -1") +
         kFence));
    up.bind(1, id).bind(2, attempt);
    up.step();
    return db_.changes() == 1;
  });
}

namespace {

std::int64_t epoch_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

void SqliteJobStore::heartbeat(const std::string& worker, const nlohmann::json& info) {
  locked([&] {
    Statement up(db_, Prepare::reuse,
                 "INSERT INTO workers (id, info, started_at, heartbeat_ms) VALUES (?, ?, ?, ?)"
                 " ON CONFLICT (id) DO UPDATE SET info = excluded.info,"
                 " heartbeat_ms = excluded.heartbeat_ms");
    up.bind(1, worker).bind(2, info.dump()).bind(3, utc_now()).bind(4, epoch_ms());
    up.step();
  });
}

void SqliteJobStore::retire_worker(const std::string& worker) {
  locked([&] {
    Statement del(db_, Prepare::reuse, "DELETE FROM workers WHERE id = ?");
    del.bind(1, worker);
    del.step();
  });
}

int SqliteJobStore::forget_workers(std::chrono::milliseconds silent_for) {
  return locked([&] {
    Statement del(db_, Prepare::reuse, "DELETE FROM workers WHERE heartbeat_ms < ?");
    del.bind(1, epoch_ms() - static_cast<std::int64_t>(silent_for.count()));
    del.step();
    return db_.changes();
  });
}

std::vector<WorkerRecord> SqliteJobStore::workers(std::chrono::milliseconds fresh) {
  return locked([&] {
    const std::int64_t now = epoch_ms();
    Statement q(db_, Prepare::reuse,
                "SELECT id, info, started_at, heartbeat_ms FROM workers WHERE heartbeat_ms > ?"
                " ORDER BY started_at, id");
    q.bind(1, now - static_cast<std::int64_t>(fresh.count()));
    std::vector<WorkerRecord> out;
    while (q.step())
      out.push_back({q.text(0), nlohmann::json::parse(q.text(1)), q.text(2),
                     static_cast<double>(now - q.integer(3)) / 1000.0});
    return out;
  });
}

std::vector<LostJob> SqliteJobStore::requeue_lost(std::chrono::milliseconds lease,
                                                  int max_attempts) {
  return locked([&] {
    Transaction tx(db_);
    struct Row {
      std::string id, worker, lost;
      int attempt;
    };
    std::vector<Row> rows;
    {
      Statement q(db_, Prepare::reuse,
                  "SELECT id, attempts, worker, lost FROM jobs WHERE state = 'running' AND NOT"
                  " EXISTS (SELECT 1 FROM workers w WHERE w.id = jobs.worker AND"
                  " w.heartbeat_ms > ?)");
      q.bind(1, epoch_ms() - static_cast<std::int64_t>(lease.count()));
      while (q.step())
        rows.push_back({q.text(0), q.text(2), q.text(3), static_cast<int>(q.integer(1))});
    }
    std::vector<LostJob> out;
    for (const auto& r : rows) {
      const auto lost = with_lost_attempt(nlohmann::json::parse(r.lost), r.attempt, r.worker);
      const bool fail = static_cast<int>(lost.size()) >= max_attempts;
      Statement up(
          db_, Prepare::reuse,
          fail ? std::string("UPDATE jobs SET rev = rev + 1, state = 'failed', finished_at = ?3,"
                             " error = ?4, outputs = '[]', eta = -1, lost = ?5") +
                     " WHERE id = ?1 AND attempts = ?2 AND state = 'running'"
               : std::string("UPDATE jobs SET rev = rev + 1, state = 'queued', owner = '',"
                             " worker = '', progress = 0, stage = '', eta = -1, lost = ?5") +
                     // ?3 and ?4 are bound but unused here (the highest index is ?5).
                     " WHERE id = ?1 AND attempts = ?2 AND state = 'running'");
      up.bind(1, r.id).bind(2, r.attempt).bind(3, utc_now());
      up.bind(4, worker_lost_error(lost, max_attempts).dump()).bind(5, lost.dump());
      up.step();
      if (db_.changes() == 1)
        out.push_back({r.id, r.attempt, r.worker, fail ? JobState::failed : JobState::queued});
    }
    tx.commit();
    return out;
  });
}

std::optional<JobRecord> SqliteJobStore::cancel_queued(const std::string& id) {
  return locked([&] {
    Statement up(
        db_, Prepare::reuse,
        "UPDATE jobs SET rev = rev + 1, state = 'canceled', finished_at = ? WHERE id = ? AND"
        " state = 'queued'");
    up.bind(1, utc_now()).bind(2, id);
    up.step();
    return get_locked(id);
  });
}

std::map<JobState, std::int64_t> SqliteJobStore::counts() {
  return locked([&] {
    auto out = rows::zero_counts();
    Statement q(db_, Prepare::reuse, "SELECT state, COUNT(*) FROM jobs GROUP BY state");
    while (q.step())
      if (auto st = parse_state(q.text(0))) out[*st] = q.integer(1);
    return out;
  });
}

std::int64_t SqliteJobStore::count(JobState state, const std::optional<std::string>& tenant) {
  return locked([&] {
    Statement q(db_, Prepare::reuse,
                "SELECT COUNT(*) FROM jobs WHERE state = ?1 AND (?2 = 0 OR tenant = ?3)");
    q.bind(1, std::string(state_name(state))).bind(2, tenant ? 1 : 0).bind(3, tenant.value_or(""));
    q.step();
    return q.integer(0);
  });
}

void SqliteJobStore::restore(const JobRecord& job) {
  locked([&] {
    Statement ins(
        db_, Prepare::reuse,
        "INSERT INTO jobs (id, state, priority, created_at, spec, device_constraint,"
        " input, idem_key, request_hash, started_at, finished_at, progress, stage,"
        " device, attempts, stages, outputs, error, owner, tenant, plan, warnings, notify)"
        " VALUES (?1, ?9, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17,"
        " ?18, ?19, ?20, ?21, ?22, ?23)");
    bind_record(ins, job);
    ins.bind(9, std::string(state_name(job.state))).bind(10, job.started_at);
    ins.bind(11, job.finished_at).bind(12, job.progress).bind(13, job.stage).bind(14, job.device);
    ins.bind(15, job.attempts).bind(16, job.stages.dump()).bind(17, job.outputs.dump());
    ins.bind(18, job.error.dump()).bind(19, job.owner);
    ins.step();
  });
}

bool SqliteJobStore::remove(const std::string& id) {
  return locked([&] {
    Statement del(db_, Prepare::reuse,
                  "DELETE FROM jobs WHERE id = ? AND state IN ('succeeded', 'failed', 'canceled')");
    del.bind(1, id);
    del.step();
    return db_.changes() == 1;
  });
}

std::vector<std::string> SqliteJobStore::list_finished_before(const std::string& cutoff,
                                                              int limit) {
  return locked([&] {
    Statement q(db_, Prepare::reuse,
                "SELECT id FROM jobs WHERE state IN ('succeeded', 'failed', 'canceled') AND"
                " finished_at < ? ORDER BY finished_at LIMIT ?");
    q.bind(1, cutoff).bind(2, limit);
    std::vector<std::string> ids;
    while (q.step()) ids.push_back(q.text(0));
    return ids;
  });
}

std::string SqliteJobStore::health() {
  try {
    // Cheap: the schema and the first page of the jobs table.
    locked([&] {
      Statement q(db_, Prepare::reuse, "SELECT COUNT(*) FROM (SELECT 1 FROM jobs LIMIT 1)");
      q.step();
    });
  } catch (const Error& e) {
    return e.what();
  }
  std::lock_guard lock(mutex_);
  return errors_.recent(kErrorMemory);
}

}  // namespace hbake::store
