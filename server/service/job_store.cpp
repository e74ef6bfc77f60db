#include "service/job_store.hpp"

#include "service/sqlite_job_store.hpp"

namespace hbake::service {

std::unique_ptr<JobStore> open_job_store(const std::filesystem::path& data_dir) {
  return std::make_unique<SqliteJobStore>((data_dir / "jobs.sqlite").string());
}

}  // namespace hbake::service
