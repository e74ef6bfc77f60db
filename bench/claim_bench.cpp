// Claim latency of the PostgreSQL job store with a deep queue (docs/cluster.md, "Benchmarks"):
// fills a database with N queued jobs (one INSERT ... SELECT generate_series), then times
// claim_next + finish, the worker's two store calls per job, R times from one connection, and
// prints the claim's query plan (EXPLAIN ANALYZE of its inner SELECT) and a JSON line of the
// figures: {"queued", "claims", "claim_ms": {"p50", "p90", "p99", "max"}, "finish_ms": {...}}.
#include <libpq-fe.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "store/pg_job_store.hpp"

namespace {

using Clock = std::chrono::steady_clock;

nlohmann::json percentiles(std::vector<double> ms) {
  std::sort(ms.begin(), ms.end());
  auto at = [&](double q) {
    return ms[std::min(ms.size() - 1,
                       static_cast<std::size_t>(q * static_cast<double>(ms.size())))];
  };
  return {{"p50", at(0.5)}, {"p90", at(0.9)}, {"p99", at(0.99)}, {"max", ms.back()}};
}

// Runs SQL on its own connection; prints the rows of a query, one per line.
bool sql(const std::string& url, const std::string& statement, bool print) {
  PGconn* c = PQconnectdb(url.c_str());
  PQsetNoticeProcessor(
      c, [](void*, const char*) {}, nullptr);
  PGresult* r = PQexec(c, statement.c_str());
  const auto status = PQresultStatus(r);
  const bool ok = status == PGRES_COMMAND_OK || status == PGRES_TUPLES_OK;
  if (!ok) std::fprintf(stderr, "%s: %s", statement.c_str(), PQresultErrorMessage(r));
  if (ok && print)
    for (int i = 0; i < PQntuples(r); ++i) std::printf("    %s\n", PQgetvalue(r, i, 0));
  PQclear(r);
  PQfinish(c);
  return ok;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"claim latency of the PostgreSQL job store with a deep queue"};
  std::string url;
  int queued = 100000, claims = 2000;
  app.add_option("--store", url, "postgresql://... of an empty database")->required();
  app.add_option("--queued", queued, "queued jobs to fill the database with")
      ->capture_default_str();
  app.add_option("--claims", claims, "claims to time")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  hbake::store::PgJobStore store(url);  // creates the schema
  const auto fill0 = Clock::now();
  // Priorities spread over 0..100 and one job in 50 for the GPU, as a studio queue would be.
  if (!sql(url,
           "INSERT INTO jobs (id, state, priority, created_at, spec, device_constraint, input)"
           " SELECT 'q' || g, 'queued', (g * 37) % 101, '2026-12-17T00:00:00.000Z', '{}',"
           " CASE WHEN g % 50 = 0 THEN 'gpu' ELSE 'any' END, '{}'"
           " FROM generate_series(1, " +
               std::to_string(queued) + ") g",
           false) ||
      !sql(url, "ANALYZE jobs", false))
    return 1;
  const double fill_s = std::chrono::duration<double>(Clock::now() - fill0).count();

  std::printf("  the claim's inner SELECT, %d queued (EXPLAIN ANALYZE):\n", queued);
  sql(url,
      "EXPLAIN ANALYZE SELECT seq FROM jobs WHERE state = 'queued' AND device_constraint IN"
      " ('any', 'pocl:0', 'cpu') ORDER BY priority DESC, seq LIMIT 1 FOR UPDATE SKIP LOCKED",
      true);

  std::vector<double> claim_ms, finish_ms;
  for (int i = 0; i < claims; ++i) {
    const auto t0 = Clock::now();
    const auto job = store.claim_next("bench/1/pocl:0", "pocl:0", "cpu");
    const auto t1 = Clock::now();
    if (!job) {
      std::fprintf(stderr, "the queue ran dry after %d claims\n", i);
      return 1;
    }
    if (!store.finish(job->id, job->attempts, hbake::store::JobState::succeeded,
                      nlohmann::json::array(), nlohmann::json::array(), nullptr))
      return 1;
    const auto t2 = Clock::now();
    claim_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    finish_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
  }
  const nlohmann::json out = {{"queued", queued},
                              {"claims", claims},
                              {"fill_seconds", fill_s},
                              {"claim_ms", percentiles(claim_ms)},
                              {"finish_ms", percentiles(finish_ms)}};
  std::printf("%s\n", out.dump().c_str());
  return 0;
}
