// One PostgreSQL connection (libpq) and what is made on it, each released by its destructor: the
// connection (finished), results (cleared) and transactions (rolled back unless committed). The
// job store, its watcher and the farm's token table all live on it.
//
// Errors: Error(insufficient_storage) for SQLSTATE class 53 (disk full, out of memory), Error(io)
// otherwise; every message starts with the caller's name for the store ("job store: ...").
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

struct pg_conn;
struct pg_result;

namespace hbake::store {

// A statement's result, cleared at the end of its scope.
class PgResult {
 public:
  explicit PgResult(pg_result* r) : r_(r) {}
  PgResult(PgResult&& o) noexcept : r_(std::move(o.r_)) {}
  PgResult(const PgResult&) = delete;
  PgResult& operator=(const PgResult&) = delete;
  PgResult& operator=(PgResult&&) = delete;

  int rows() const;
  int columns() const;
  // Rows an INSERT, UPDATE or DELETE changed.
  int affected() const;

  // One row, as rows::read_raw reads it.
  struct Row {
    const pg_result* r;
    int row;
    std::string text(int col) const;  // "" for NULL
    std::int64_t integer(int col) const;
    double real(int col) const;
  };
  Row row(int i) const { return Row{r_.get(), i}; }
  pg_result* get() const { return r_.get(); }

 private:
  struct Clear {
    void operator()(pg_result* r) const;
  };
  std::unique_ptr<pg_result, Clear> r_;
};

// A statement parameter: text, or NULL.
using PgParam = std::optional<std::string>;

// One statement (PQexecParams, also without parameters), or, for `script`, the text as several
// statements when there are no parameters (PQexec: migrations).
enum class Sql { statement, script };

class PgConn {
 public:
  // Connects to `url` with defaults for a studio network: give up connecting after 10 s, and
  // notice a server that went silent mid-statement within about 25 s (TCP keepalives), instead
  // of the system's hours (the URL's own settings win). Never throws: see ok().
  explicit PgConn(const std::string& url);
  ~PgConn();
  PgConn(const PgConn&) = delete;
  PgConn& operator=(const PgConn&) = delete;

  bool ok() const;
  // Reconnects with the same settings (PQreset); ok() tells whether it worked.
  void reset();
  // libpq's last message for the connection, without its trailing newline.
  std::string error_message() const;
  // NOTICEs (CREATE ... IF NOT EXISTS) are not the daemon's output: dropped from here on.
  void silence_notices();
  int socket() const;
  pg_conn* get() const { return c_.get(); }

  // Runs `sql` with `params` ($1, $2, ...); throws "<owner>: <first line of sql>: <message>".
  PgResult run(const std::string& sql, const std::vector<PgParam>& params = {},
               Sql kind = Sql::script, const char* owner = "job store");

 private:
  struct Finish {
    void operator()(pg_conn* c) const;
  };
  std::unique_ptr<pg_conn, Finish> c_;
};

// BEGIN ... COMMIT, rolled back if the scope ends before commit() on a live connection.
class PgTransaction {
 public:
  explicit PgTransaction(PgConn& c);
  ~PgTransaction();
  PgTransaction(const PgTransaction&) = delete;
  PgTransaction& operator=(const PgTransaction&) = delete;
  void commit();

 private:
  PgConn& c_;
  bool done_ = false;
};

// Parameters as text: integers in decimal, doubles round-tripping (NaN, +-Infinity as
// PostgreSQL spells them).
std::string pg_number(std::int64_t v);
std::string pg_number(int v);
std::string pg_number(double v);

// `url` with its password replaced by ***, quoted, for messages.
std::string pg_url_for_messages(const std::string& url);

}  // namespace hbake::store
