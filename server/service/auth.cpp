#include "service/auth.hpp"

#include <openssl/rand.h>
#include <sqlite3.h>

#include <algorithm>
#include <cmath>

#include "common/error.hpp"
#include "common/sha256.hpp"
#include "service/job.hpp"

namespace hbake::service {

const char* scope_name(Scope s) {
  switch (s) {
    case Scope::read:
      return "read";
    case Scope::submit:
      return "submit";
    case Scope::admin:
      return "admin";
  }
  return "read";
}

std::optional<Scope> parse_scope(const std::string& s) {
  for (Scope v : {Scope::read, Scope::submit, Scope::admin})
    if (s == scope_name(v)) return v;
  return std::nullopt;
}

namespace {

constexpr auto kCacheFor = std::chrono::seconds(2);

bool valid_label(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
           c == '_' || c == '-';
  });
}

}  // namespace

struct TokenStore::Db {
  sqlite3* db = nullptr;

  [[noreturn]] void fail(const std::string& what) const {
    throw Error(ErrorCode::io, "token store: " + what + ": " + (db ? sqlite3_errmsg(db) : "?"));
  }
  // One statement, its text parameters bound in order; `row` sees each result row.
  template <class Row>
  void run(const char* sql, const std::vector<std::string>& params, Row row) const {
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db, sql, -1, &st, nullptr) != SQLITE_OK) fail(sql);
    for (std::size_t i = 0; i < params.size(); ++i)
      sqlite3_bind_text(st, static_cast<int>(i + 1), params[i].c_str(),
                        static_cast<int>(params[i].size()), SQLITE_TRANSIENT);
    int rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) row(st);
    sqlite3_finalize(st);
    if (rc != SQLITE_DONE) fail(sql);
  }
  void run(const char* sql, const std::vector<std::string>& params = {}) const {
    run(sql, params, [](sqlite3_stmt*) {});
  }
  static std::string text(sqlite3_stmt* st, int col) {
    const auto* p = sqlite3_column_text(st, col);
    return p ? reinterpret_cast<const char*>(p) : "";
  }
};

TokenStore::TokenStore(const std::filesystem::path& data_dir) : db_(std::make_unique<Db>()) {
  const auto path = data_dir / "tokens.sqlite";
  if (sqlite3_open_v2(path.c_str(), &db_->db,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                      nullptr) != SQLITE_OK) {
    const std::string why = db_->db ? sqlite3_errmsg(db_->db) : "out of memory";
    sqlite3_close(db_->db);
    db_->db = nullptr;
    throw Error(ErrorCode::io, "token store: cannot open " + path.string() + ": " + why);
  }
  sqlite3_busy_timeout(db_->db, 5000);
  try {
    db_->run("PRAGMA journal_mode=WAL");
    db_->run(
        "CREATE TABLE IF NOT EXISTS tokens ("
        " hash TEXT PRIMARY KEY, name TEXT NOT NULL, tenant TEXT NOT NULL, scope TEXT NOT NULL,"
        " created_at TEXT NOT NULL, revoked_at TEXT NOT NULL DEFAULT '')");
    db_->run(
        "CREATE UNIQUE INDEX IF NOT EXISTS tokens_valid_name ON tokens(name)"
        " WHERE revoked_at = ''");
  } catch (...) {
    sqlite3_close(db_->db);
    throw;
  }
}

TokenStore::~TokenStore() {
  if (db_ && db_->db) sqlite3_close(db_->db);
}

std::string TokenStore::create(const std::string& name, const std::string& tenant, Scope scope) {
  if (!valid_label(name))
    throw Error(ErrorCode::invalid_spec, "token name must be 1-64 of A-Z a-z 0-9 . _ -", "name");
  if (!valid_label(tenant))
    throw Error(ErrorCode::invalid_spec, "tenant must be 1-64 of A-Z a-z 0-9 . _ -", "tenant");
  unsigned char raw[24];
  if (RAND_bytes(raw, sizeof raw) != 1) throw Error(ErrorCode::internal, "no random bytes");
  static constexpr char kHex[] = "0123456789abcdef";
  std::string token = "hbk_";
  for (unsigned char b : raw) {
    token.push_back(kHex[b >> 4]);
    token.push_back(kHex[b & 15]);
  }
  std::lock_guard lock(mutex_);
  bool taken = false;
  db_->run("SELECT 1 FROM tokens WHERE name = ? AND revoked_at = ''", {name},
           [&](sqlite3_stmt*) { taken = true; });
  if (taken)
    throw Error(ErrorCode::invalid_spec,
                "a token named '" + name + "' exists; revoke it first or pick another name",
                "name");
  db_->run("INSERT INTO tokens (hash, name, tenant, scope, created_at) VALUES (?, ?, ?, ?, ?)",
           {sha256_hex(token), name, tenant, scope_name(scope), utc_now()});
  return token;
}

std::vector<TokenInfo> TokenStore::list() {
  std::lock_guard lock(mutex_);
  std::vector<TokenInfo> out;
  db_->run(
      "SELECT hash, name, tenant, scope, created_at, revoked_at FROM tokens"
      " ORDER BY created_at, name",
      {}, [&](sqlite3_stmt* st) {
        TokenInfo t;
        t.id = Db::text(st, 0).substr(0, 12);
        t.name = Db::text(st, 1);
        t.tenant = Db::text(st, 2);
        t.scope = parse_scope(Db::text(st, 3)).value_or(Scope::read);
        t.created_at = Db::text(st, 4);
        t.revoked_at = Db::text(st, 5);
        out.push_back(std::move(t));
      });
  return out;
}

bool TokenStore::revoke(const std::string& name_or_id) {
  std::lock_guard lock(mutex_);
  db_->run(
      "UPDATE tokens SET revoked_at = ? WHERE revoked_at = '' AND"
      " (name = ? OR (length(?) >= 8 AND substr(hash, 1, length(?)) = ?))",
      {utc_now(), name_or_id, name_or_id, name_or_id, name_or_id});
  const bool changed = sqlite3_changes(db_->db) > 0;
  cache_.clear();
  return changed;
}

std::optional<Principal> TokenStore::authenticate(const std::string& token) {
  if (token.empty() || token.size() > 256) return std::nullopt;
  const std::string hash = sha256_hex(token);
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard lock(mutex_);
  if (auto it = cache_.find(hash); it != cache_.end() && it->second.until > now)
    return it->second.principal;
  std::optional<Principal> found;
  db_->run("SELECT name, tenant, scope FROM tokens WHERE hash = ? AND revoked_at = ''", {hash},
           [&](sqlite3_stmt* st) {
             found = Principal{Db::text(st, 0), Db::text(st, 1),
                               parse_scope(Db::text(st, 2)).value_or(Scope::read)};
           });
  if (cache_.size() > 10'000) cache_.clear();  // unknown tokens must not grow it without bound
  cache_[hash] = {found, now + kCacheFor};
  return found;
}

int TokenStore::count_valid() {
  std::lock_guard lock(mutex_);
  int n = 0;
  db_->run("SELECT count(*) FROM tokens WHERE revoked_at = ''", {},
           [&](sqlite3_stmt* st) { n = sqlite3_column_int(st, 0); });
  return n;
}

int TenantLimiter::take_submission(const std::string& tenant) {
  if (per_minute_ <= 0) return 0;
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard lock(mutex_);
  auto [it, fresh] = buckets_.try_emplace(tenant);
  Bucket& b = it->second;
  const double rate = per_minute_ / 60.0;  // per second
  if (fresh) {
    b.tokens = per_minute_;
  } else {
    const double dt = std::chrono::duration<double>(now - b.refilled).count();
    b.tokens = std::min<double>(per_minute_, b.tokens + dt * rate);
  }
  b.refilled = now;
  if (b.tokens >= 1.0) {
    b.tokens -= 1.0;
    return 0;
  }
  return std::max(1, static_cast<int>(std::ceil((1.0 - b.tokens) / rate)));
}

}  // namespace hbake::service
