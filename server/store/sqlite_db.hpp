// One SQLite connection and what is made on it, each released by its destructor: the database
// (closed), prepared statements (finalized, or reset and unbound when kept for reuse) and
// transactions (rolled back unless committed). The job store and the token table both live on it.
//
// Errors: Error(insufficient_storage) when SQLite reports a full disk (SQLITE_FULL), Error(io)
// otherwise; every message starts with the owner's name ("job store: ...").
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>

struct sqlite3;
struct sqlite3_stmt;

namespace hbake::store {

class SqliteDb {
 public:
  // Opens (creating it if missing) the file at `path` for `owner` ("job store", "token store"),
  // with a 5 s busy timeout. `serialized`: SQLite's own mutex on the connection, for an owner
  // that calls it from several threads without a lock of its own.
  SqliteDb(const std::string& path, std::string owner, bool serialized = false);
  ~SqliteDb();
  SqliteDb(const SqliteDb&) = delete;
  SqliteDb& operator=(const SqliteDb&) = delete;

  // Runs SQL text of one or more statements without results.
  void exec(const std::string& sql);
  // Rows changed by the last INSERT, UPDATE or DELETE; the rowid of the last INSERT.
  int changes() const;
  std::int64_t last_insert_rowid() const;

  // Throws the connection's last error, as "<owner>: <context>: <SQLite's message>".
  [[noreturn]] void fail(const std::string& context) const;
  const std::string& owner() const { return owner_; }
  sqlite3* handle() const { return db_.get(); }

  // The statement for `sql`, prepared once for the connection's life (prepare is most of a
  // simple query's cost: 18 % of the daemon's CPU under wrk on GET /v1/jobs/{id} before this).
  sqlite3_stmt* reusable(const std::string& sql);

 private:
  struct Close {
    void operator()(sqlite3* db) const;
  };
  struct Finalize {
    void operator()(sqlite3_stmt* statement) const;
  };
  std::string owner_;
  std::unique_ptr<sqlite3, Close> db_;
  // Declared after db_: destroyed (finalized) before the connection closes.
  std::unordered_map<std::string, std::unique_ptr<sqlite3_stmt, Finalize>> reusable_;
};

// How a statement is prepared: for this use only (finalized at the end of its scope), or taken
// from the connection's reusable ones (reset and unbound at the end of its scope, so it holds no
// read transaction and no stale binding).
enum class Prepare { once, reuse };

class SqliteStatement {
 public:
  SqliteStatement(SqliteDb& db, Prepare how, const std::string& sql);
  ~SqliteStatement();
  SqliteStatement(const SqliteStatement&) = delete;
  SqliteStatement& operator=(const SqliteStatement&) = delete;

  SqliteStatement& bind(int i, const std::string& v);
  SqliteStatement& bind(int i, std::int64_t v);
  SqliteStatement& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  SqliteStatement& bind(int i, double v);
  // True while there is a row.
  bool step();
  int columns() const;
  std::string text(int col) const;  // "" for NULL
  std::int64_t integer(int col) const;
  double real(int col) const;

 private:
  SqliteDb& db_;
  sqlite3_stmt* statement_ = nullptr;
  Prepare how_;
};

// BEGIN IMMEDIATE ... COMMIT, rolled back if the scope ends before commit().
class SqliteTransaction {
 public:
  explicit SqliteTransaction(SqliteDb& db);
  ~SqliteTransaction();
  SqliteTransaction(const SqliteTransaction&) = delete;
  SqliteTransaction& operator=(const SqliteTransaction&) = delete;
  void commit();

 private:
  SqliteDb& db_;
  bool done_ = false;
};

}  // namespace hbake::store
