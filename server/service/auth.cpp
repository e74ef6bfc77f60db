#include "service/auth.hpp"

#include <openssl/rand.h>

#include <algorithm>
#include <cmath>

#include "common/error.hpp"
#include "common/sha256.hpp"
#include "store/job.hpp"
#include "store/token_table.hpp"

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

TokenStore::TokenStore(const std::filesystem::path& data_dir, const std::string& store)
    : db_(store::open_token_table(data_dir, store)) {}

TokenStore::~TokenStore() = default;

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
  const bool taken =
      !db_->run("SELECT 1 FROM tokens WHERE name = ? AND revoked_at = ''", {name}).empty();
  if (taken)
    throw Error(ErrorCode::invalid_spec,
                "a token named '" + name + "' exists; revoke it first or pick another name",
                "name");
  db_->run("INSERT INTO tokens (hash, name, tenant, scope, created_at) VALUES (?, ?, ?, ?, ?)",
           {sha256_hex(token), name, tenant, scope_name(scope), store::utc_now()});
  return token;
}

std::vector<TokenInfo> TokenStore::list() {
  std::lock_guard lock(mutex_);
  std::vector<TokenInfo> out;
  for (const auto& r : db_->run("SELECT hash, name, tenant, scope, created_at, revoked_at FROM"
                                " tokens ORDER BY created_at, name",
                                {})) {
    TokenInfo t;
    t.id = r[0].substr(0, 12);
    t.name = r[1];
    t.tenant = r[2];
    t.scope = parse_scope(r[3]).value_or(Scope::read);
    t.created_at = r[4];
    t.revoked_at = r[5];
    out.push_back(std::move(t));
  }
  return out;
}

bool TokenStore::revoke(const std::string& name_or_id) {
  std::lock_guard lock(mutex_);
  const bool changed =
      !db_->run(
              "UPDATE tokens SET revoked_at = ? WHERE revoked_at = '' AND (name = ? OR"
              " (length(CAST(? AS TEXT)) >= 8 AND substr(hash, 1, length(CAST(? AS TEXT))) ="
              " ?)) RETURNING hash",
              {store::utc_now(), name_or_id, name_or_id, name_or_id, name_or_id})
           .empty();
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
  for (const auto& r : db_->run(
           "SELECT name, tenant, scope FROM tokens WHERE hash = ? AND revoked_at = ''", {hash}))
    found = Principal{r[0], r[1], parse_scope(r[2]).value_or(Scope::read)};
  if (cache_.size() > 10'000) cache_.clear();  // unknown tokens must not grow it without bound
  cache_[hash] = {found, now + kCacheFor};
  return found;
}

int TokenStore::count_valid() {
  std::lock_guard lock(mutex_);
  const auto rows = db_->run("SELECT count(*) FROM tokens WHERE revoked_at = ''", {});
  return rows.empty() ? 0 : std::stoi(rows[0][0]);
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
