// The schema a farm's PostgreSQL database holds (the jobs, workers and tokens tables), versioned
// in the table hbake_schema and migrated on open under an advisory lock, so daemons starting at
// once migrate it once. A database written by a newer hbaked is refused.
#pragma once

#include <string>

namespace hbake::store {

class PgConn;

// The schema version this build writes (hbake_schema.version).
inline constexpr int kPgSchemaVersion = 4;

// Creates or migrates the schema on `c` to kPgSchemaVersion, in one transaction. `where` names
// the database in messages. Throws Error(io).
void migrate_pg_schema(PgConn& c, const std::string& where);

}  // namespace hbake::store
