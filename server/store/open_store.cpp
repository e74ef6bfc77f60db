#include "store/open_store.hpp"

#include "common/error.hpp"
#include "store/pg_job_store.hpp"
#include "store/sqlite_job_store.hpp"

namespace hbake::store {

bool is_postgres_url(const std::string& store) {
  return store.rfind("postgresql://", 0) == 0 || store.rfind("postgres://", 0) == 0;
}

std::unique_ptr<JobStore> open_job_store(const std::filesystem::path& data_dir,
                                         const std::string& store) {
  if (store.empty() || store == "sqlite")
    return std::make_unique<SqliteJobStore>((data_dir / "jobs.sqlite").string());
  if (is_postgres_url(store)) return std::make_unique<PgJobStore>(store);
  throw Error(ErrorCode::invalid_spec,
              "--store is sqlite (DATA/jobs.sqlite, the default) or a PostgreSQL URL "
              "(postgresql://USER@HOST:PORT/DATABASE), not '" +
                  store + "'",
              "store");
}

}  // namespace hbake::store
