#include "store/pg_schema.hpp"

#include <iterator>

#include "common/error.hpp"
#include "store/pg_conn.hpp"

namespace hbake::store {
namespace {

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
    // 2: `plan` holds the typed plan a worker runs (bake/plan_json.hpp), no longer the explained
    // one; older rows' plans are dropped and planned again from their spec (load_typed_job).
    "UPDATE jobs SET plan = 'null'",
    // 3: the job's warnings (a JSON array of sentences), set at submission.
    "ALTER TABLE jobs ADD COLUMN warnings TEXT NOT NULL DEFAULT '[]'",
    // 4: the URL told when the job ends ('' for none), set at submission.
    "ALTER TABLE jobs ADD COLUMN notify TEXT NOT NULL DEFAULT ''",
};
// (Part of 1.) Every change of a job is announced to the farm's daemons (watch()).
constexpr const char* kNotifyTrigger =
    "CREATE FUNCTION hbake_job_changed() RETURNS trigger LANGUAGE plpgsql AS $$"
    " BEGIN PERFORM pg_notify('hbake_jobs', NEW.id); RETURN NULL; END $$;"
    "CREATE TRIGGER jobs_changed AFTER INSERT OR UPDATE ON jobs FOR EACH ROW"
    " EXECUTE FUNCTION hbake_job_changed()";
static_assert(std::size(kMigrations) == kPgSchemaVersion);

// Any number: the advisory lock every opening daemon takes while it reads and migrates the schema.
constexpr const char* kMigrationLock = "SELECT pg_advisory_xact_lock(7368227465)";

}  // namespace

void migrate_pg_schema(PgConn& c, const std::string& where) {
  PgTransaction tx(c);
  c.run(kMigrationLock);
  c.run("CREATE TABLE IF NOT EXISTS hbake_schema (version INTEGER NOT NULL)");
  const PgResult r = c.run("SELECT version FROM hbake_schema");
  const int version = r.rows() == 0 ? 0 : static_cast<int>(r.row(0).integer(0));
  if (version > kPgSchemaVersion)
    throw Error(ErrorCode::io, "job store: " + where + " has schema version " +
                                   std::to_string(version) + "; this hbaked reads up to " +
                                   std::to_string(kPgSchemaVersion));
  for (int v = version; v < kPgSchemaVersion; ++v) {
    c.run(kMigrations[v]);
    if (v == 0) c.run(kNotifyTrigger);
  }
  if (r.rows() == 0)
    c.run("INSERT INTO hbake_schema (version) VALUES ($1)", {pg_number(kPgSchemaVersion)});
  else if (version != kPgSchemaVersion)
    c.run("UPDATE hbake_schema SET version = $1", {pg_number(kPgSchemaVersion)});
  tx.commit();
}

}  // namespace hbake::store
