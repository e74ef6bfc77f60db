// Which store a daemon opens: `--store` is "sqlite" (DATA/jobs.sqlite, one daemon) or a
// PostgreSQL URL (a farm's shared database).
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "store/job_store.hpp"

namespace hbake::store {

// Whether `--store` names a PostgreSQL database (postgresql:// or postgres://).
bool is_postgres_url(const std::string& store);

// The daemon's store, created or migrated on open: `store` "sqlite" or "" is data_dir/jobs.sqlite
// (sqlite_job_store.hpp), a postgresql:// URL a shared database (pg_job_store.hpp); anything else
// is Error(invalid_spec, field "store").
std::unique_ptr<JobStore> open_job_store(const std::filesystem::path& data_dir,
                                         const std::string& store = "sqlite");

}  // namespace hbake::store
