// Where the token store (service/auth.hpp) keeps its table: DATA/tokens.sqlite beside a daemon's
// own SQLite queue, or the table `tokens` of a farm's PostgreSQL database (part of the job
// store's schema there, pg_schema.hpp), so every daemon of the farm knows every token.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace hbake::store {

// SQL with '?' placeholders, text in and out.
class TokenTable {
 public:
  virtual ~TokenTable() = default;
  using Row = std::vector<std::string>;
  // Runs one statement; its result rows (empty for a statement without RETURNING). Throws
  // Error(io), or Error(insufficient_storage) on a full disk.
  virtual std::vector<Row> run(const std::string& sql, const std::vector<std::string>& params) = 0;
};

// The table for `store` as open_job_store takes it ("sqlite"/"": DATA/tokens.sqlite; a
// postgresql:// URL: that database, on a connection of its own), with the tokens table created.
// Throws Error(io).
std::unique_ptr<TokenTable> open_token_table(const std::filesystem::path& data_dir,
                                             const std::string& store);

}  // namespace hbake::store
