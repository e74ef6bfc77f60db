#include "store/token_table.hpp"

#include <mutex>

#include "common/durable_file.hpp"
#include "common/error.hpp"
#include "store/open_store.hpp"
#include "store/pg_conn.hpp"
#include "store/pg_schema.hpp"
#include "store/sqlite_db.hpp"

namespace hbake::store {
namespace {

constexpr const char* kOwner = "token store";

// DATA/tokens.sqlite, for a daemon with its own SQLite store.
class SqliteTokenTable final : public TokenTable {
 public:
  explicit SqliteTokenTable(const std::filesystem::path& path)
      : db_(path.string(), kOwner, /*serialized=*/true) {
    db_.exec("PRAGMA journal_mode=WAL");
    db_.exec(
        "CREATE TABLE IF NOT EXISTS tokens ("
        " hash TEXT PRIMARY KEY, name TEXT NOT NULL, tenant TEXT NOT NULL, scope TEXT NOT NULL,"
        " created_at TEXT NOT NULL, revoked_at TEXT NOT NULL DEFAULT '');"
        "CREATE UNIQUE INDEX IF NOT EXISTS tokens_valid_name ON tokens(name)"
        " WHERE revoked_at = ''");
  }

  std::vector<Row> run(const std::string& sql, const std::vector<std::string>& params) override {
    SqliteStatement st(db_, Prepare::once, sql);
    for (std::size_t i = 0; i < params.size(); ++i) st.bind(static_cast<int>(i + 1), params[i]);
    std::vector<Row> rows;
    while (st.step()) {
      Row r;
      for (int c = 0; c < st.columns(); ++c) r.push_back(st.text(c));
      rows.push_back(std::move(r));
    }
    return rows;
  }

 private:
  SqliteDb db_;
};

// The table `tokens` of a farm's database, on a connection of its own.
class PgTokenTable final : public TokenTable {
 public:
  explicit PgTokenTable(const std::string& url) : conn_(url) {
    if (!conn_.ok())
      throw Error(ErrorCode::io,
                  std::string(kOwner) +
                      ": cannot connect to the job store's database: " + conn_.error_message());
    conn_.silence_notices();
    migrate_pg_schema(conn_, "the job store's database");  // the token table is part of it
  }

  std::vector<Row> run(const std::string& sql, const std::vector<std::string>& params) override {
    std::string numbered;  // '?' -> $1, $2, ... (the statements hold no '?' in literals)
    int n = 0;
    for (const char ch : sql)
      numbered += ch == '?' ? "$" + std::to_string(++n) : std::string(1, ch);
    std::lock_guard lock(mutex_);
    if (!conn_.ok()) conn_.reset();
    const PgResult r = conn_.run(numbered, std::vector<PgParam>(params.begin(), params.end()),
                                 Sql::statement, kOwner);
    std::vector<Row> rows;
    for (int i = 0; i < r.rows(); ++i) {
      Row row;
      for (int c = 0; c < r.columns(); ++c) row.push_back(r.row(i).text(c));
      rows.push_back(std::move(row));
    }
    return rows;
  }

 private:
  PgConn conn_;
  std::mutex mutex_;
};

}  // namespace

std::unique_ptr<TokenTable> open_token_table(const std::filesystem::path& data_dir,
                                             const std::string& store) {
  if (is_postgres_url(store)) return std::make_unique<PgTokenTable>(store);
  // `hbaked token create` may come before the first `serve`: the folder is made as serve makes it.
  create_directories_durably(data_dir);
  return std::make_unique<SqliteTokenTable>(data_dir / "tokens.sqlite");
}

}  // namespace hbake::store
