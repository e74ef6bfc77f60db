#include "store/sqlite_db.hpp"

#include <sqlite3.h>

#include "common/error.hpp"

namespace hbake::store {
namespace {

// A full disk (SQLITE_FULL) is insufficient_storage, so a submission answers 507; the rest io.
ErrorCode code_of(int rc) {
  return (rc & 0xff) == SQLITE_FULL ? ErrorCode::insufficient_storage : ErrorCode::io;
}

}  // namespace

void SqliteDb::Close::operator()(sqlite3* db) const {
  sqlite3_close(db);
}

void SqliteDb::Finalize::operator()(sqlite3_stmt* statement) const {
  sqlite3_finalize(statement);
}

SqliteDb::SqliteDb(const std::string& path, std::string owner, bool serialized)
    : owner_(std::move(owner)) {
  sqlite3* db = nullptr;
  const int flags =
      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | (serialized ? SQLITE_OPEN_FULLMUTEX : 0);
  const int rc = sqlite3_open_v2(path.c_str(), &db, flags, nullptr);
  db_.reset(db);  // closed by the destructor of db_, also on failure
  if (rc != SQLITE_OK)
    throw Error(ErrorCode::io, owner_ + ": cannot open '" + path +
                                   "': " + (db ? sqlite3_errmsg(db) : "out of memory"));
  sqlite3_busy_timeout(db, 5000);
}

SqliteDb::~SqliteDb() = default;

void SqliteDb::exec(const std::string& sql) {
  char* err = nullptr;
  if (const int rc = sqlite3_exec(handle(), sql.c_str(), nullptr, nullptr, &err); rc != SQLITE_OK) {
    const std::string message = err ? err : "?";
    sqlite3_free(err);
    throw Error(code_of(rc), owner_ + ": " + sql + ": " + message);
  }
}

int SqliteDb::changes() const {
  return sqlite3_changes(handle());
}

std::int64_t SqliteDb::last_insert_rowid() const {
  return sqlite3_last_insert_rowid(handle());
}

void SqliteDb::fail(const std::string& context) const {
  throw Error(code_of(sqlite3_errcode(handle())),
              owner_ + ": " + context + ": " + sqlite3_errmsg(handle()));
}

sqlite3_stmt* SqliteDb::reusable(const std::string& sql) {
  auto& slot = reusable_[sql];
  if (!slot) {
    sqlite3_stmt* statement = nullptr;
    if (sqlite3_prepare_v3(handle(), sql.c_str(), -1, SQLITE_PREPARE_PERSISTENT, &statement,
                           nullptr) != SQLITE_OK) {
      reusable_.erase(sql);
      fail(sql);
    }
    slot.reset(statement);
  }
  return slot.get();
}

SqliteStatement::SqliteStatement(SqliteDb& db, Prepare how, const std::string& sql)
    : db_(db), how_(how) {
  if (how == Prepare::reuse) {
    statement_ = db.reusable(sql);
  } else if (sqlite3_prepare_v2(db.handle(), sql.c_str(), -1, &statement_, nullptr) != SQLITE_OK) {
    db.fail(sql);
  }
}

SqliteStatement::~SqliteStatement() {
  if (how_ == Prepare::once) {
    sqlite3_finalize(statement_);
    return;
  }
  sqlite3_reset(statement_);
  sqlite3_clear_bindings(statement_);
}

SqliteStatement& SqliteStatement::bind(int i, const std::string& v) {
  sqlite3_bind_text(statement_, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
  return *this;
}

SqliteStatement& SqliteStatement::bind(int i, std::int64_t v) {
  sqlite3_bind_int64(statement_, i, v);
  return *this;
}

SqliteStatement& SqliteStatement::bind(int i, double v) {
  sqlite3_bind_double(statement_, i, v);
  return *this;
}

bool SqliteStatement::step() {
  const int rc = sqlite3_step(statement_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  db_.fail("step");
}

int SqliteStatement::columns() const {
  return sqlite3_column_count(statement_);
}

std::string SqliteStatement::text(int col) const {
  const auto* p = sqlite3_column_text(statement_, col);
  return p ? reinterpret_cast<const char*>(p) : "";
}

std::int64_t SqliteStatement::integer(int col) const {
  return sqlite3_column_int64(statement_, col);
}

double SqliteStatement::real(int col) const {
  return sqlite3_column_double(statement_, col);
}

SqliteTransaction::SqliteTransaction(SqliteDb& db) : db_(db) {
  db_.exec("BEGIN IMMEDIATE");
}

SqliteTransaction::~SqliteTransaction() {
  if (!done_) sqlite3_exec(db_.handle(), "ROLLBACK", nullptr, nullptr, nullptr);
}

void SqliteTransaction::commit() {
  db_.exec("COMMIT");
  done_ = true;
}

}  // namespace hbake::store
