#include "store/pg_conn.hpp"

#include <libpq-fe.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "common/error.hpp"

namespace hbake::store {
namespace {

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

}  // namespace

void PgResult::Clear::operator()(pg_result* r) const {
  PQclear(r);
}

int PgResult::rows() const {
  return PQntuples(r_.get());
}

int PgResult::columns() const {
  return PQnfields(r_.get());
}

int PgResult::affected() const {
  return std::atoi(PQcmdTuples(r_.get()));
}

std::string PgResult::Row::text(int col) const {
  return PQgetisnull(r, row, col) ? std::string() : std::string(PQgetvalue(r, row, col));
}

std::int64_t PgResult::Row::integer(int col) const {
  return std::strtoll(PQgetvalue(r, row, col), nullptr, 10);
}

double PgResult::Row::real(int col) const {
  return std::strtod(PQgetvalue(r, row, col), nullptr);
}

void PgConn::Finish::operator()(pg_conn* c) const {
  PQfinish(c);
}

PgConn::PgConn(const std::string& url) {
  const char* keys[] = {
      "connect_timeout", "keepalives", "keepalives_idle", "keepalives_interval", "keepalives_count",
      "dbname",          nullptr};
  const char* values[] = {"10", "1", "10", "5", "3", url.c_str(), nullptr};
  c_.reset(PQconnectdbParams(keys, values, /*expand_dbname=*/1));
}

PgConn::~PgConn() = default;

bool PgConn::ok() const {
  return c_ && PQstatus(c_.get()) == CONNECTION_OK;
}

void PgConn::reset() {
  if (c_) PQreset(c_.get());
}

std::string PgConn::error_message() const {
  return c_ ? trimmed(PQerrorMessage(c_.get())) : "out of memory";
}

void PgConn::silence_notices() {
  PQsetNoticeProcessor(
      c_.get(), [](void*, const char*) {}, nullptr);
}

int PgConn::socket() const {
  return PQsocket(c_.get());
}

PgResult PgConn::run(const std::string& sql, const std::vector<PgParam>& params, Sql kind,
                     const char* owner) {
  std::vector<const char*> values;
  values.reserve(params.size());
  for (const auto& p : params) values.push_back(p ? p->c_str() : nullptr);
  PgResult res(params.empty() && kind == Sql::script
                   ? PQexec(get(), sql.c_str())
                   : PQexecParams(get(), sql.c_str(), static_cast<int>(values.size()), nullptr,
                                  values.data(), nullptr, nullptr, 0));
  const auto status = PQresultStatus(res.get());
  if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK)
    throw Error(code_of(res.get()),
                std::string(owner) + ": " + head(sql) + ": " +
                    trimmed(res.get() ? PQresultErrorMessage(res.get()) : PQerrorMessage(get())));
  return res;
}

PgTransaction::PgTransaction(PgConn& c) : c_(c) {
  c_.run("BEGIN");
}

PgTransaction::~PgTransaction() {
  if (!done_ && c_.ok()) PQclear(PQexec(c_.get(), "ROLLBACK"));
}

void PgTransaction::commit() {
  c_.run("COMMIT");
  done_ = true;
}

std::string pg_number(std::int64_t v) {
  return std::to_string(v);
}

std::string pg_number(int v) {
  return std::to_string(v);
}

std::string pg_number(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "Infinity" : "-Infinity";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string pg_url_for_messages(const std::string& url) {
  std::string u = url;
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

}  // namespace hbake::store
