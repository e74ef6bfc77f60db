#include "store/pg_job_store.hpp"

#include <libpq-fe.h>
#include <poll.h>

#include <cstdio>
#include <memory>

#include "common/error.hpp"
#include "store/pg_schema.hpp"
#include "store/store_rows.hpp"

namespace hbake::store {
namespace {

using rows::kColumns;
using rows::RawRow;
using rows::read_raw;
using rows::read_row;
using Result = PgResult;
using Param = PgParam;
using Transaction = PgTransaction;

// Every fenced update matches the job only while it runs under the caller's attempt ($1 the id,
// $2 the attempt).
constexpr const char* kFence = " WHERE id = $1 AND attempts = $2 AND state = 'running'";

// The record's own columns, $1..$8 then $20, $21 (as the SQLite store numbers them).
std::vector<Param> record_params(const JobRecord& job) {
  std::vector<Param> p(23);
  p[0] = job.id;
  p[1] = pg_number(job.priority);
  p[2] = job.created_at;
  p[3] = rows::spec_text(job);
  p[4] = job.device_constraint;
  p[5] = job.input.dump();
  // Without a key, idem_key stays NULL: NULLs never collide in the unique index.
  if (!job.idempotency_key.empty()) p[6] = job.idempotency_key;
  p[7] = job.request_hash;
  p[19] = job.tenant;
  p[20] = rows::plan_text(job);
  p[21] = job.warnings.dump();
  p[22] = job.notify;
  return p;
}

std::string select_where(const char* condition) {
  return std::string("SELECT ") + kColumns + " FROM jobs WHERE " + condition;
}

}  // namespace

template <class F>
auto PgJobStore::locked(F f) {
  std::lock_guard lock(mutex_);
  try {
    if (!conn_.ok()) {
      conn_.reset();
      if (!conn_.ok())
        throw Error(ErrorCode::io, "job store: cannot reach " + pg_url_for_messages(url_) + ": " +
                                       conn_.error_message());
      // Connected again: the failures of the lost connection no longer hold /readyz back.
      errors_.forget();
    }
    return f();
  } catch (const Error& e) {
    errors_.remember(e.what());
    throw;
  }
}

PgJobStore::PgJobStore(const std::string& url) : url_(url), conn_(url) {
  if (!conn_.ok())
    throw Error(ErrorCode::io, "job store: cannot connect to " + pg_url_for_messages(url_) + ": " +
                                   conn_.error_message());
  conn_.silence_notices();
  migrate_pg_schema(conn_, pg_url_for_messages(url_));
}

PgJobStore::~PgJobStore() {
  unwatch();
}

void PgJobStore::unwatch() {
  stop_watch_ = true;
  if (watcher_.joinable()) watcher_.join();
}

namespace {

// A connection that LISTENs on the job channel, or null while the server is away.
std::unique_ptr<PgConn> listening_connection(const std::string& url) {
  auto c = std::make_unique<PgConn>(url);
  if (!c->ok()) return nullptr;
  try {
    c->run("LISTEN hbake_jobs");
  } catch (const Error&) {
    return nullptr;
  }
  return c;
}

}  // namespace

void PgJobStore::watch(std::function<void(const std::string& id)> on_change) {
  if (watcher_.joinable()) return;
  watcher_ = std::thread([this, on_change = std::move(on_change)] {
    std::unique_ptr<PgConn> c;
    while (!stop_watch_) {
      if (!c || !c->ok()) {
        c = listening_connection(url_);
        if (!c) {
          std::this_thread::sleep_for(std::chrono::seconds(1));  // the server is away: retry
          continue;
        }
      }
      pollfd fd{c->socket(), POLLIN, 0};
      if (::poll(&fd, 1, 250) > 0 && !PQconsumeInput(c->get())) continue;  // broken: reconnect
      while (PGnotify* n = PQnotifies(c->get())) {
        const std::string id = n->extra ? n->extra : "";
        PQfreemem(n);
        try {
          if (!id.empty()) on_change(id);
        } catch (const std::exception& e) {
          std::fprintf(stderr, "hbaked: job store watch: %s\n", e.what());
        }
      }
    }
  });
}

JobRecord PgJobStore::insert_or_get(JobRecord job) {
  return locked([&] {
    Transaction tx(conn_);
    std::vector<Param> p = record_params(job);
    p.resize(8);
    p.push_back(job.tenant);
    p.push_back(rows::plan_text(job));
    p.push_back(job.warnings.dump());
    p.push_back(job.notify);
    const Result ins = conn_.run(
        "INSERT INTO jobs (id, state, priority, created_at, spec,"
        " device_constraint, input, idem_key, request_hash, tenant, plan, warnings, notify)"
        " VALUES ($1, 'queued', $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12)"
        " ON CONFLICT (tenant, idem_key) DO NOTHING RETURNING seq",
        p);
    if (ins.rows() == 0) {  // a job of this tenant holds the key
      const Result q = conn_.run(select_where("idem_key = $1 AND tenant = $2"),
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
    const Result q = conn_.run(select_where("id = $1"), {id});
    if (q.rows() == 0) return std::nullopt;
    return read_raw(q.row(0));
  });
  if (!row) return std::nullopt;
  return std::move(*row).parse();
}

std::optional<JobRevision> PgJobStore::revision(const std::string& id) {
  return locked([&]() -> std::optional<JobRevision> {
    const Result q = conn_.run("SELECT seq, rev, tenant FROM jobs WHERE id = $1", {id});
    if (q.rows() == 0) return std::nullopt;
    const auto r = q.row(0);
    return JobRevision{r.integer(0), r.integer(1), r.text(2)};
  });
}

std::optional<JobRecord> PgJobStore::find_by_idempotency_key(const std::string& key,
                                                             const std::string& tenant) {
  auto row = locked([&]() -> std::optional<RawRow> {
    const Result q = conn_.run(select_where("idem_key = $1 AND tenant = $2"), {key, tenant});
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
    const Result q =
        conn_.run(select_where("($1 = '' OR state = $1) AND ($2::bigint = 0 OR seq < $2)"
                               " AND ($4::int = 0 OR tenant = $5)"
                               " ORDER BY seq DESC LIMIT $3"),
                  {state ? std::string(state_name(*state)) : std::string(), pg_number(before_seq),
                   pg_number(limit), pg_number(tenant ? 1 : 0), tenant.value_or("")});
    std::vector<RawRow> rows;
    rows.reserve(static_cast<std::size_t>(q.rows()));
    for (int i = 0; i < q.rows(); ++i) rows.push_back(read_raw(q.row(i)));
    return rows;
  });
  return rows::parse_all(std::move(rows));
}

std::optional<JobRecord> PgJobStore::claim_next(const std::string& owner,
                                                const std::string& device_id,
                                                const std::string& device_kind) {
  return locked([&]() -> std::optional<JobRecord> {
    // The first queued row no other transaction holds: a second daemon claiming at the same time
    // skips it and takes the next, rather than waiting or claiming it twice.
    const Result q = conn_.run(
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
    const Result q = conn_.run(
        std::string("UPDATE jobs SET rev = rev + 1, progress = $3, stage = $4, eta = $5") + kFence +
            " RETURNING cancel_requested",
        {id, pg_number(attempt), pg_number(fraction), stage, pg_number(eta_seconds)});
    return q.rows() == 1 ? ProgressAck{true, q.row(0).integer(0) != 0} : ProgressAck{};
  });
}

bool PgJobStore::request_cancel(const std::string& id) {
  return locked([&] {
    return conn_
               .run(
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
    return conn_
               .run(std::string("UPDATE jobs SET rev = rev + 1, state = $3, finished_at = $4,"
                                " stages = $5, outputs = $6, error = $7, eta = -1") +
                        (succeeded ? ", progress = 1, stage = 'done'" : "") + kFence,
                    // A job that did not succeed has no outputs, whatever it wrote before it
                    // stopped.
                    {id, pg_number(attempt), std::string(state_name(state)), utc_now(),
                     stages.dump(), succeeded ? outputs.dump() : std::string("[]"), error.dump()})
               .affected() == 1;
  });
}

bool PgJobStore::requeue(const std::string& id, int attempt) {
  return locked([&] {
    return conn_
               .run(std::string("UPDATE jobs SET rev = rev + 1, state = 'queued', owner = '',"
                                " worker = '', progress = 0, stage = '', eta = -1") +
                        kFence,
                    {id, pg_number(attempt)})
               .affected() == 1;
  });
}

void PgJobStore::heartbeat(const std::string& worker, const nlohmann::json& info) {
  locked([&] {
    conn_.run(
        "INSERT INTO workers (id, info, started_at) VALUES ($1, $2, $3) ON CONFLICT (id) DO"
        " UPDATE SET info = EXCLUDED.info, heartbeat_at = now()",
        {worker, info.dump(), utc_now()});
  });
}

void PgJobStore::retire_worker(const std::string& worker) {
  locked([&] { conn_.run("DELETE FROM workers WHERE id = $1", {worker}); });
}

int PgJobStore::forget_workers(std::chrono::milliseconds silent_for) {
  return locked([&] {
    const Result r = conn_.run(
        "DELETE FROM workers WHERE heartbeat_at < now() - $1 * interval"
        " '1 millisecond'",
        {pg_number(static_cast<std::int64_t>(silent_for.count()))});
    return r.affected();
  });
}

std::vector<WorkerRecord> PgJobStore::workers(std::chrono::milliseconds fresh) {
  return locked([&] {
    const Result q = conn_.run(
        "SELECT id, info, started_at, EXTRACT(EPOCH FROM now() - heartbeat_at)"
        " FROM workers WHERE heartbeat_at > now() - $1 * interval '1 millisecond'"
        " ORDER BY started_at, id",
        {pg_number(static_cast<std::int64_t>(fresh.count()))});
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
    const Result q = conn_.run(
        "SELECT j.id, j.attempts, j.worker, j.lost FROM jobs j WHERE"
        " j.state = 'running' AND NOT EXISTS (SELECT 1 FROM workers w WHERE"
        " w.id = j.worker AND w.heartbeat_at > now() - $1 * interval"
        " '1 millisecond') FOR UPDATE OF j SKIP LOCKED",
        {pg_number(static_cast<std::int64_t>(lease.count()))});
    std::vector<LostJob> out;
    for (int i = 0; i < q.rows(); ++i) {
      const auto r = q.row(i);
      const std::string id = r.text(0), worker = r.text(2);
      const int attempt = static_cast<int>(r.integer(1));
      const auto lost = with_lost_attempt(nlohmann::json::parse(r.text(3)), attempt, worker);
      const bool fail = static_cast<int>(lost.size()) >= max_attempts;
      const int changed =
          fail
              ? conn_
                    .run(std::string("UPDATE jobs SET rev = rev + 1, state = 'failed',"
                                     " finished_at = $3, error = $4, outputs = '[]', eta = -1,"
                                     " lost = $5") +
                             kFence,
                         {id, pg_number(attempt), utc_now(),
                          worker_lost_error(lost, max_attempts).dump(), lost.dump()})
                    .affected()
              : conn_
                    .run(
                        std::string("UPDATE jobs SET rev = rev + 1, state = 'queued', owner = '',"
                                    " worker = '', progress = 0, stage = '', eta = -1, lost = $3") +
                            kFence,
                        {id, pg_number(attempt), lost.dump()})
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
    conn_.run(
        "UPDATE jobs SET rev = rev + 1, state = 'canceled', finished_at = $2 WHERE id = $1 AND"
        " state = 'queued'",
        {id, utc_now()});
    const Result q = conn_.run(select_where("id = $1"), {id});
    if (q.rows() == 0) return std::nullopt;
    return read_raw(q.row(0));
  });
  if (!row) return std::nullopt;
  return std::move(*row).parse();
}

std::map<JobState, std::int64_t> PgJobStore::counts() {
  return locked([&] {
    auto out = rows::zero_counts();
    const Result q = conn_.run("SELECT state, COUNT(*) FROM jobs GROUP BY state");
    for (int i = 0; i < q.rows(); ++i)
      if (auto st = parse_state(q.row(i).text(0))) out[*st] = q.row(i).integer(1);
    return out;
  });
}

std::int64_t PgJobStore::count(JobState state, const std::optional<std::string>& tenant) {
  return locked([&] {
    return conn_
        .run("SELECT COUNT(*) FROM jobs WHERE state = $1 AND ($2::int = 0 OR tenant = $3)",
             {std::string(state_name(state)), pg_number(tenant ? 1 : 0), tenant.value_or("")})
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
    p[11] = pg_number(job.progress);
    p[12] = job.stage;
    p[13] = job.device;
    p[14] = pg_number(job.attempts);
    p[15] = job.stages.dump();
    p[16] = job.outputs.dump();
    p[17] = job.error.dump();
    p[18] = job.owner;
    conn_.run(
        "INSERT INTO jobs (id, state, priority, created_at, spec, device_constraint,"
        " input, idem_key, request_hash, started_at, finished_at, progress, stage,"
        " device, attempts, stages, outputs, error, owner, tenant, plan, warnings, notify)"
        " VALUES ($1, $9, $2, $3, $4, $5, $6, $7, $8, $10, $11, $12, $13, $14, $15, $16, $17,"
        " $18, $19, $20, $21, $22, $23)",
        p);
  });
}

bool PgJobStore::remove(const std::string& id) {
  return locked([&] {
    return conn_
               .run(
                   "DELETE FROM jobs WHERE id = $1 AND state IN ('succeeded', 'failed', "
                   "'canceled')",
                   {id})
               .affected() == 1;
  });
}

std::vector<std::string> PgJobStore::list_finished_before(const std::string& cutoff, int limit) {
  return locked([&] {
    const Result q = conn_.run(
        "SELECT id FROM jobs WHERE state IN ('succeeded', 'failed', 'canceled')"
        " AND finished_at < $1 ORDER BY finished_at LIMIT $2",
        {cutoff, pg_number(limit)});
    std::vector<std::string> ids;
    for (int i = 0; i < q.rows(); ++i) ids.push_back(q.row(i).text(0));
    return ids;
  });
}

std::string PgJobStore::health() {
  // Twice at most: a server that restarted leaves the connection broken until a call fails on
  // it; the second try reconnects.
  for (int tries = 0;; ++tries) {
    try {
      locked([&] { conn_.run("SELECT 1 FROM jobs LIMIT 1"); });
      break;
    } catch (const Error& e) {
      std::lock_guard lock(mutex_);
      if (tries == 1 || conn_.ok()) return e.what();
    }
  }
  std::lock_guard lock(mutex_);
  return errors_.recent(kErrorMemory);
}

}  // namespace hbake::store
