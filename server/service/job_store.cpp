#include "service/job_store.hpp"

#include "common/error.hpp"
#include "service/pg_job_store.hpp"
#include "service/sqlite_job_store.hpp"

namespace hbake::service {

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

}  // namespace hbake::service
