// Who may do what: bearer tokens, their scopes and tenants (docs/api.md, "Authentication").
//
// A token is shown once, when it is created (`hbaked token create`); the daemon keeps only its
// SHA-256. Each token names a tenant and a scope: `read` sees its tenant's jobs, outputs, devices
// and metrics; `submit` also submits and cancels; `admin` does everything, for every tenant. A
// job belongs to the tenant that submitted it; another tenant's job does not exist for a token
// (404), except for admin.
//
// Tokens live apart from the queue, in DATA/tokens.sqlite, or for a farm on PostgreSQL in the
// table `tokens` of its database (store/token_table.hpp) (every daemon of the farm then knows every
// token): the CLI adds and revokes them while daemons run, and a daemon reads them per request
// (cached for a second or two), so a revocation takes effect within that.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace hbake::store {
class TokenTable;
}

namespace hbake::service {

// Ordered: each scope includes the ones before it.
enum class Scope { read, submit, admin };

const char* scope_name(Scope s);
std::optional<Scope> parse_scope(const std::string& s);

// The caller of one request. With `--auth none` every caller is the anonymous admin of tenant "".
struct Principal {
  std::string token_name;  // empty: anonymous (auth none)
  std::string tenant;
  Scope scope = Scope::admin;

  bool allows(Scope wanted) const { return static_cast<int>(scope) >= static_cast<int>(wanted); }
  // Whether this caller may see a job of `job_tenant`.
  bool sees(const std::string& job_tenant) const {
    return scope == Scope::admin || job_tenant == tenant;
  }
};

struct TokenInfo {
  std::string id;  // the first 12 hex digits of the token's SHA-256: safe to show and log
  std::string name, tenant;
  Scope scope = Scope::read;
  std::string created_at, revoked_at;  // ISO 8601 UTC; revoked_at empty while valid
};

class TokenStore {
 public:
  // DATA/tokens.sqlite, or with `store` a postgresql:// URL (job_store.hpp, open_job_store) the
  // table `tokens` of that database; created on first use. Throws Error(io).
  explicit TokenStore(const std::filesystem::path& data_dir, const std::string& store = "sqlite");
  ~TokenStore();
  TokenStore(const TokenStore&) = delete;
  TokenStore& operator=(const TokenStore&) = delete;

  // A new token (returned in full, the only time it exists outside the caller). Names are
  // unique among tokens not revoked; a tenant is 1-64 of [A-Za-z0-9._-]. Throws
  // Error(invalid_spec) naming the field.
  std::string create(const std::string& name, const std::string& tenant, Scope scope);
  std::vector<TokenInfo> list();
  // Revokes the valid token called `name_or_id` (its name or its id); false if there is none.
  bool revoke(const std::string& name_or_id);
  // The principal of a presented token; nullopt when unknown or revoked.
  std::optional<Principal> authenticate(const std::string& token);
  // How many valid tokens exist.
  int count_valid();

 private:
  std::unique_ptr<store::TokenTable> db_;
  std::mutex mutex_;
  struct Cached {
    std::optional<Principal> principal;
    std::chrono::steady_clock::time_point until;
  };
  std::map<std::string, Cached> cache_;  // by token hash
};

// Submissions per minute and queued jobs per tenant (0: no limit). Thread-safe.
class TenantLimiter {
 public:
  TenantLimiter(int submissions_per_minute, int max_queued_per_tenant)
      : per_minute_(submissions_per_minute), max_queued_(max_queued_per_tenant) {}
  // Takes one submission from the tenant's allowance; 0 when allowed, else the seconds until
  // the next one is (for Retry-After).
  int take_submission(const std::string& tenant);
  int max_queued() const { return max_queued_; }

 private:
  int per_minute_, max_queued_;
  std::mutex mutex_;
  struct Bucket {
    double tokens = 0;
    std::chrono::steady_clock::time_point refilled;
  };
  std::map<std::string, Bucket> buckets_;
};

}  // namespace hbake::service
