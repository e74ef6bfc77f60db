// The job store's contract (job_store_contract_test.cpp) on a real PostgreSQL server started for
// this run (pg_server.hpp), one fresh database per test; and what only the PostgreSQL store does:
// the URL through open_job_store, daemons starting at once migrating once, a server that is not
// there or goes away, the password kept out of messages.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "common/error.hpp"
#include "job_store_contract.hpp"
#include "pg_server.hpp"
#include "service/auth.hpp"
#include "store/open_store.hpp"
#include "store/pg_job_store.hpp"

namespace hbake::service {
namespace {

using namespace hbake::store;  // the store under test

using hbake::testing::PgServer;

// One server for the whole binary, started before the first test.
PgServer& server() {
  static PgServer s;
  return s;
}

std::string database_for(const std::string& test) {
  std::string name = "t_";
  for (const char ch : test) {
    const auto c = static_cast<unsigned char>(ch);
    name += std::isalnum(c) ? static_cast<char>(std::tolower(c)) : '_';
  }
  return name.substr(0, 60);
}

class PgBackend final : public StoreBackend {
 public:
  explicit PgBackend(const std::string& test) : db_(database_for(test)) {
    server().drop_database(db_);
    server().create_database(db_);
  }
  ~PgBackend() override { server().drop_database(db_); }
  std::unique_ptr<JobStore> open() override { return std::make_unique<PgJobStore>(url()); }
  void sql(const std::string& statements) override { server().sql(statements, db_); }
  int schema_version() override {
    return static_cast<int>(server().scalar("SELECT version FROM hbake_schema", db_));
  }
  void set_schema_version(int version) override {
    sql("UPDATE hbake_schema SET version = " + std::to_string(version));
  }
  int current_version() const override { return PgJobStore::kSchemaVersion; }
  std::string url() const { return server().url(db_); }
  const std::string& name() const { return db_; }

 private:
  std::string db_;
};

INSTANTIATE_TEST_SUITE_P(Postgres, JobStoreContract,
                         ::testing::Values(BackendFactory{
                             "postgresql", [](const std::string& test) {
                               return std::make_unique<PgBackend>(test);
                             }}));

class PgStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    backend_ = std::make_unique<PgBackend>(
        std::string("x_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  }
  void TearDown() override { backend_.reset(); }
  std::unique_ptr<PgBackend> backend_;
};

TEST_F(PgStoreTest, OpenJobStoreTakesThePostgresUrl) {
  EXPECT_TRUE(is_postgres_url("postgresql://u@h/db"));
  EXPECT_TRUE(is_postgres_url("postgres://u@h/db"));
  EXPECT_FALSE(is_postgres_url("sqlite"));
  EXPECT_FALSE(is_postgres_url("postgresql:/h"));
  const auto dir = std::filesystem::temp_directory_path() / "hbake-pg-open-unused";
  std::string url = backend_->url();
  url.replace(0, std::string("postgresql").size(), "postgres");  // the short scheme too
  {
    const auto store = open_job_store(dir, url);
    store->insert_or_get(make_job("j"));
  }
  EXPECT_FALSE(std::filesystem::exists(dir));  // no SQLite file, no data dir touched
  EXPECT_TRUE(PgJobStore(backend_->url()).get("j"));
  EXPECT_EQ(backend_->schema_version(), PgJobStore::kSchemaVersion);
}

// Daemons of a farm restarted together open a fresh database at the same moment: the schema is
// created once (advisory lock), and every one of them opens.
TEST_F(PgStoreTest, DaemonsOpeningAFreshDatabaseAtOnceMigrateOnce) {
  std::atomic<int> opened{0};
  std::vector<std::thread> daemons;
  for (int i = 0; i < 6; ++i)
    daemons.emplace_back([&] {
      try {
        PgJobStore store(backend_->url());
        store.insert_or_get(make_job("j" + std::to_string(opened.fetch_add(1))));
      } catch (const Error& e) {
        ADD_FAILURE() << e.what();
      }
    });
  for (auto& t : daemons) t.join();
  EXPECT_EQ(opened.load(), 6);
  EXPECT_EQ(server().scalar("SELECT COUNT(*) FROM hbake_schema", backend_->name()), 1);
  EXPECT_EQ(PgJobStore(backend_->url()).count(JobState::queued, std::nullopt), 6);
}

// Daemons with --auth token starting together on a fresh database: the token table is part of
// the migrated schema, so none of them races another to create it.
TEST_F(PgStoreTest, TokenStoresOpeningAFreshDatabaseAtOnceAllOpen) {
  std::atomic<int> opened{0};
  std::vector<std::thread> daemons;
  for (int i = 0; i < 6; ++i)
    daemons.emplace_back([&] {
      try {
        TokenStore tokens("/nonexistent-data-dir", backend_->url());
        if (tokens.count_valid() == 0) ++opened;
      } catch (const Error& e) {
        ADD_FAILURE() << e.what();
      }
    });
  for (auto& t : daemons) t.join();
  EXPECT_EQ(opened.load(), 6);
  TokenStore tokens("/nonexistent-data-dir", backend_->url());
  const std::string token = tokens.create("farm", "studio", Scope::submit);
  const auto who = TokenStore("/nonexistent-data-dir", backend_->url()).authenticate(token);
  ASSERT_TRUE(who);
  EXPECT_EQ(who->tenant, "studio");
  EXPECT_FALSE(std::filesystem::exists("/nonexistent-data-dir"));
}

// No server at the address: Error(io) naming it, with the password masked.
TEST_F(PgStoreTest, AnUnreachableServerIsAClearErrorWithoutThePassword) {
  const std::string url = "postgresql://hbake:s3cret-pw@127.0.0.1:1/nowhere?connect_timeout=2";
  try {
    PgJobStore store(url);
    FAIL() << "connected to nothing";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.code(), ErrorCode::io);
    EXPECT_NE(what.find("cannot connect to 'postgresql://hbake:***@127.0.0.1:1/nowhere"),
              std::string::npos)
        << what;
    EXPECT_EQ(what.find("s3cret-pw"), std::string::npos) << what;
  }
}

// A server that takes the connection and never answers (a hung host behind a proxy): the store
// gives up after its default connect timeout (10 s) with a clear error instead of hanging the
// daemon's start for good.
TEST_F(PgStoreTest, AServerThatNeverAnswersTimesOut) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::listen(fd, 4), 0);  // the kernel completes the handshake; nobody ever speaks
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  const std::string url = "postgresql://hbake@127.0.0.1:" + std::to_string(ntohs(a.sin_port)) +
                          "/nowhere?sslmode=disable";
  const auto t0 = std::chrono::steady_clock::now();
  try {
    PgJobStore store(url);
    FAIL() << "connected to a silent server";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::io);
    EXPECT_NE(std::string(e.what()).find("cannot connect to"), std::string::npos) << e.what();
  }
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(took, 8.0);
  EXPECT_LT(took, 30.0);
  ::close(fd);
}

// The server ends the daemon's session (a restart, a failover, an admin): the call it breaks
// fails with Error(io), and the next call reconnects with nothing lost. health() reconnects too
// and then reports the store healthy at once: /readyz does not hold a failure of a connection
// that is gone against a server that answers (issue 29; it waited 10 s before).
TEST_F(PgStoreTest, ABrokenConnectionFailsOneCallAndReconnects) {
  PgJobStore store(backend_->url());
  store.insert_or_get(make_job("before"));
  server().sql("SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = '" +
               backend_->name() + "' AND pid <> pg_backend_pid()");
  EXPECT_THROW(store.get("before"), Error);
  EXPECT_EQ(store.health(), "");
  const auto again = store.get("before");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->state, JobState::queued);
  store.insert_or_get(make_job("after"));
  EXPECT_EQ(store.count(JobState::queued, std::nullopt), 2);
}

// A key that is not valid UTF-8 cannot be stored as PostgreSQL text: a clear error, not a
// half-written job.
TEST_F(PgStoreTest, TextTheDatabaseCannotHoldIsRefusedWhole) {
  PgJobStore store(backend_->url());
  try {
    store.insert_or_get(make_job("bad", 50, "any", std::string("k\xff\xfe")));
    FAIL() << "stored invalid UTF-8";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::io);
  }
  EXPECT_FALSE(store.get("bad"));
  EXPECT_EQ(store.count(JobState::queued, std::nullopt), 0);
}

// A daemon hears at once of what the others do: watch() reports the id of every job another
// connection inserts or changes (LISTEN/NOTIFY), and reconnects when its session is cut.
TEST_F(PgStoreTest, WatchHearsEveryChangeAnotherConnectionMakes) {
  PgJobStore watcher(backend_->url());
  std::mutex m;
  std::condition_variable cv;
  std::vector<std::string> heard;
  watcher.watch([&](const std::string& id) {
    std::lock_guard lock(m);
    heard.push_back(id);
    cv.notify_all();
  });
  auto wait_for = [&](std::size_t n) {
    std::unique_lock lock(m);
    return cv.wait_for(lock, std::chrono::seconds(10), [&] { return heard.size() >= n; });
  };
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // LISTEN in place
  PgJobStore other(backend_->url());
  other.insert_or_get(make_job("a"));
  ASSERT_TRUE(wait_for(1));
  const auto job = other.claim_next("w/1/pocl:0", "pocl:0", "cpu");
  ASSERT_TRUE(job);
  ASSERT_TRUE(other.update_progress("a", job->attempts, 0.5, "normals", 1.0));
  ASSERT_TRUE(wait_for(3));
  {
    std::lock_guard lock(m);
    EXPECT_EQ(heard, (std::vector<std::string>{"a", "a", "a"}));
  }
  // The server ends the watcher's session: it listens again and hears the next change.
  server().sql("SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = '" +
               backend_->name() + "' AND query LIKE 'LISTEN%'");
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  other.insert_or_get(make_job("b"));
  ASSERT_TRUE(wait_for(4)) << "no notification after the reconnect";
  std::lock_guard lock(m);
  EXPECT_EQ(heard.back(), "b");
}

}  // namespace
}  // namespace hbake::service
