// The job store's contract (job_store_contract_test.cpp) on temporary SQLite files, and what only
// the SQLite store does: migration from the first release's schema, the data dir's file, the
// integrity check on open, the data-dir lock and the missing-store guard.
#include <gtest/gtest.h>

#include <sqlite3.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "bake/spec.hpp"
#include "common/error.hpp"
#include "job_store_contract.hpp"
#include "service/data_dir.hpp"
#include "store/job.hpp"
#include "store/open_store.hpp"
#include "store/sqlite_job_store.hpp"

namespace hbake::service {
namespace {

using namespace hbake::store;  // the store under test

namespace fs = std::filesystem;
using nlohmann::json;

// Raw SQL on a database file, for the schema tests.
void sql(const fs::path& path, const std::string& statement) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  char* err = nullptr;
  const int rc = sqlite3_exec(db, statement.c_str(), nullptr, nullptr, &err);
  const std::string message = err ? err : "";
  sqlite3_free(err);
  sqlite3_close(db);
  ASSERT_EQ(rc, SQLITE_OK) << message;
}

int user_version(const fs::path& path) {
  sqlite3* db = nullptr;
  sqlite3_stmt* stmt = nullptr;
  int version = -1;
  if (sqlite3_open(path.c_str(), &db) == SQLITE_OK &&
      sqlite3_prepare_v2(db, "PRAGMA user_version", -1, &stmt, nullptr) == SQLITE_OK &&
      sqlite3_step(stmt) == SQLITE_ROW)
    version = sqlite3_column_int(stmt, 0);
  sqlite3_finalize(stmt);
  sqlite3_close(db);
  return version;
}

class JobStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("hbake-store-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path db() const { return dir_ / "jobs.sqlite"; }

  fs::path dir_;
};

class SqliteBackend final : public StoreBackend {
 public:
  explicit SqliteBackend(const std::string& test)
      : dir_(fs::temp_directory_path() /
             ("hbake-store-" + std::to_string(::getpid()) + "-" + test)) {
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  ~SqliteBackend() override { fs::remove_all(dir_); }
  std::unique_ptr<JobStore> open() override {
    return std::make_unique<SqliteJobStore>(db().string());
  }
  void sql(const std::string& statements) override { hbake::service::sql(db(), statements); }
  int schema_version() override { return user_version(db()); }
  void set_schema_version(int version) override {
    hbake::service::sql(db(), "PRAGMA user_version = " + std::to_string(version));
  }
  int current_version() const override { return SqliteJobStore::kSchemaVersion; }

 private:
  fs::path db() const { return dir_ / "jobs.sqlite"; }
  fs::path dir_;
};

INSTANTIATE_TEST_SUITE_P(Sqlite, JobStoreContract,
                         ::testing::Values(BackendFactory{"sqlite", [](const std::string& test) {
                                                            return std::make_unique<SqliteBackend>(
                                                                test);
                                                          }}));

// An Idempotency-Key replay matches its stored job by request hash; a job stored before
// format.compression "auto" became the default (its spec normalised with "zip") still matches a
// replay of the same request, and nothing else does.
TEST(RequestHash, ReplaysMatchAcrossTheCompressionDefault) {
  const nlohmann::json spec = parse_spec(nlohmann::json::object()).to_json();
  ASSERT_EQ(spec["format"]["compression"], "auto");
  const std::string digest = "abc123";
  EXPECT_TRUE(same_request(request_hash(spec, digest), spec, digest));
  nlohmann::json old = spec;
  old["format"]["compression"] = "zip";
  EXPECT_TRUE(same_request(request_hash(old, digest), spec, digest));
  nlohmann::json piz = spec;
  piz["format"]["compression"] = "piz";
  EXPECT_FALSE(same_request(request_hash(piz, digest), spec, digest));
  EXPECT_FALSE(same_request(request_hash(spec, "other input"), spec, digest));
  // A request that names its compression matches only itself.
  EXPECT_FALSE(same_request(request_hash(spec, digest), piz, digest));
  EXPECT_FALSE(same_request(request_hash(old, digest), piz, digest));
}

// A database the first release wrote (user_version 0, no owner column) opens with its jobs,
// which can then be claimed.
TEST_F(JobStoreTest, MigratesTheFirstSchemaKeepingItsJobs) {
  // The first release's statements, verbatim.
  sql(db(),
      "CREATE TABLE IF NOT EXISTS jobs ("
      " seq INTEGER PRIMARY KEY AUTOINCREMENT,"
      " id TEXT NOT NULL UNIQUE, state TEXT NOT NULL, priority INTEGER NOT NULL,"
      " created_at TEXT NOT NULL, started_at TEXT NOT NULL DEFAULT '',"
      " finished_at TEXT NOT NULL DEFAULT '', spec TEXT NOT NULL,"
      " device_constraint TEXT NOT NULL, input TEXT NOT NULL,"
      " progress REAL NOT NULL DEFAULT 0, stage TEXT NOT NULL DEFAULT '',"
      " eta REAL NOT NULL DEFAULT -1, device TEXT NOT NULL DEFAULT '',"
      " attempts INTEGER NOT NULL DEFAULT 0, stages TEXT NOT NULL DEFAULT '[]',"
      " outputs TEXT NOT NULL DEFAULT '[]', error TEXT NOT NULL DEFAULT 'null',"
      " idem_key TEXT, request_hash TEXT NOT NULL DEFAULT '');"
      "CREATE UNIQUE INDEX IF NOT EXISTS jobs_idem ON jobs(idem_key);"
      "CREATE INDEX IF NOT EXISTS jobs_queue ON jobs(state, priority DESC, seq);");
  // A job a crash left running (attempt 1) and one still queued.
  sql(db(),
      "INSERT INTO jobs (id, state, priority, created_at, spec, device_constraint, input,"
      " attempts, device, stage, idem_key, request_hash) VALUES"
      " ('old-running', 'running', 60, '2026-01-01T00:00:00.000Z', '{\"outputs\":[\"ao\"]}',"
      "  'any', '{\"filename\":\"old.png\"}', 1, 'pocl:0', 'normals', 'k-old', 'h1'),"
      " ('old-queued', 'queued', 40, '2026-01-01T00:00:01.000Z', '{}', 'any', '{}', 0, '',"
      "  '', NULL, 'h2')");
  ASSERT_EQ(user_version(db()), 0);

  SqliteJobStore store(db().string());
  EXPECT_EQ(user_version(db()), SqliteJobStore::kSchemaVersion);
  const auto old = store.get("old-running");
  ASSERT_TRUE(old);
  EXPECT_EQ(old->state, JobState::running);
  EXPECT_EQ(old->priority, 60);
  EXPECT_EQ(spec_json(*old), parse_spec(json{{"outputs", {"ao"}}}).to_json());
  EXPECT_EQ(old->input["filename"], "old.png");
  EXPECT_EQ(old->attempts, 1);
  EXPECT_EQ(old->owner, "");
  EXPECT_EQ(store.find_by_idempotency_key("k-old", "")->id, "old-running");
  EXPECT_EQ(store.count(JobState::queued, std::nullopt), 1);

  EXPECT_EQ(store.requeue_lost(std::chrono::milliseconds(0), 3).size(), 1u);
  const auto claimed = store.claim_next("host/2/pocl:0", "pocl:0", "cpu");
  ASSERT_TRUE(claimed);
  EXPECT_EQ(claimed->id, "old-running");  // priority 60 before 40
  EXPECT_EQ(claimed->attempts, 2);
  EXPECT_EQ(store.get("old-running")->owner, "host/2/pocl:0");
  EXPECT_TRUE(
      store.finish("old-running", 2, JobState::succeeded, json::array(), json::array(), nullptr));
  // Opening the migrated file again is a no-op.
  SqliteJobStore again(db().string());
  EXPECT_EQ(again.get("old-running")->state, JobState::succeeded);
  EXPECT_EQ(again.get("old-queued")->state, JobState::queued);
}

TEST_F(JobStoreTest, OpenJobStoreUsesTheDataDir) {
  {
    const auto store = open_job_store(dir_);
    store->insert_or_get(make_job("j"));
  }
  EXPECT_TRUE(fs::exists(dir_ / "jobs.sqlite"));
  SqliteJobStore store(db().string());
  EXPECT_TRUE(store.get("j"));
}

TEST_F(JobStoreTest, OpenJobStoreRefusesAnUnknownStore) {
  for (const char* store : {"mysql://db/hbake", "sqlite:", "postgresql:/x", "SQLITE"}) {
    try {
      open_job_store(dir_, store);
      FAIL() << "opened --store " << store;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::invalid_spec) << store;
      EXPECT_EQ(e.field(), "store") << store;
      EXPECT_NE(std::string(e.what()).find(store), std::string::npos) << e.what();
    }
  }
  EXPECT_FALSE(fs::exists(db()));
}

// A damaged page is found when the store opens, not by every request afterwards.
TEST_F(JobStoreTest, QuickCheckRefusesADamagedFile) {
  {
    SqliteJobStore store(db().string());
    for (int i = 0; i < 20; ++i) store.insert_or_get(make_job("j" + std::to_string(i)));
  }
  ASSERT_FALSE(fs::exists(dir_ / "jobs.sqlite-wal"));  // checkpointed on close
  {
    std::fstream f(db(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(4096);  // page 2 (4 KiB pages): a b-tree page of the schema
    const std::string garbage(4096, '\xa5');
    f.write(garbage.data(), static_cast<std::streamsize>(garbage.size()));
  }
  try {
    SqliteJobStore store(db().string());
    FAIL() << "opened a damaged database";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::io);
    const std::string what = e.what();
    EXPECT_NE(what.find("is damaged (quick_check"), std::string::npos) << what;
    EXPECT_NE(what.find("hbaked store recover"), std::string::npos) << what;
  }
}

TEST(DataDir, SecondLockOnTheSameDirNamesTheHolder) {
  const fs::path dir = fs::temp_directory_path() / ("hbake-lock-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  {
    DataDirLock first(dir);
    try {
      DataDirLock second(dir);
      FAIL() << "locked twice";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find((dir / "hbaked.lock").string()), std::string::npos) << what;
      EXPECT_NE(what.find("pid " + std::to_string(::getpid())), std::string::npos) << what;
    }
  }
  DataDirLock again(dir);  // released with the first
  fs::remove_all(dir);
}

// A succeeded job's maps are read from out/, or from its attempt's folder in the moment before
// that folder becomes out/ (the store has accepted the finish, the rename is still to come).
TEST(DataDir, OutputsAreFoundBeforeAndAfterTheirAttemptIsPublished) {
  const fs::path dir = fs::temp_directory_path() / ("hbake-publish-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  auto read = [](const fs::path& p) {
    std::ifstream in(p);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  const fs::path attempt = attempt_out_dir(dir, "j", 3);
  EXPECT_EQ(attempt, dir / "jobs" / "j" / "attempt-3");
  fs::create_directories(attempt);
  std::ofstream(attempt / "normal.exr") << "maps";
  EXPECT_EQ(output_path(dir, "j", 3, "normal.exr"), attempt / "normal.exr");
  publish_attempt_outputs(dir, "j", 3);
  EXPECT_FALSE(fs::exists(attempt));
  EXPECT_EQ(output_path(dir, "j", 3, "normal.exr"), dir / "jobs" / "j" / "out" / "normal.exr");
  EXPECT_EQ(read(output_path(dir, "j", 3, "normal.exr")), "maps");
  // A later publish replaces what an interrupted one left in out/.
  fs::create_directories(attempt_out_dir(dir, "j", 4));
  std::ofstream(attempt_out_dir(dir, "j", 4) / "normal.exr") << "newer";
  publish_attempt_outputs(dir, "j", 4);
  EXPECT_EQ(read(dir / "jobs" / "j" / "out" / "normal.exr"), "newer");
  fs::remove_all(dir);
}

TEST(DataDir, MissingOrEmptyStoreBesideJobFoldersIsRefused) {
  const fs::path dir = fs::temp_directory_path() / ("hbake-present-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "jobs");
  EXPECT_NO_THROW(check_store_present(dir));  // a fresh data dir
  fs::create_directories(dir / "jobs" / "0123456789abcdef");
  for (bool exists : {false, true}) {
    if (exists) std::ofstream(dir / "jobs.sqlite").flush();  // 0 bytes
    try {
      check_store_present(dir);
      FAIL() << "accepted a " << (exists ? "empty" : "missing") << " store";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(exists ? "is empty" : "is missing"), std::string::npos) << what;
      EXPECT_NE(what.find("hbaked store recover --data-dir " + dir.string()), std::string::npos)
          << what;
    }
  }
  { SqliteJobStore store((dir / "jobs.sqlite").string()); }
  EXPECT_NO_THROW(check_store_present(dir));  // a real database
  fs::remove_all(dir);
}

}  // namespace
}  // namespace hbake::service
