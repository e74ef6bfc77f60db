// The job store's contract, run on every backend: a backend gives the suite fresh stores on one
// database (a temporary SQLite file, a temporary PostgreSQL database) and a raw SQL door for the
// tests that damage or age it. job_store_contract_test.cpp holds the tests; each backend's test
// file instantiates them (INSTANTIATE_TEST_SUITE_P(Name, JobStoreContract, Values(factory))).
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <memory>
#include <ostream>
#include <string>

#include "bake/planner.hpp"
#include "store/job.hpp"
#include "store/job_store.hpp"

namespace hbake::store {

class StoreBackend {
 public:
  virtual ~StoreBackend() = default;
  // A new connection to this test's database; every call sees the same jobs.
  virtual std::unique_ptr<JobStore> open() = 0;
  // Runs statements on the database outside any store.
  virtual void sql(const std::string& statements) = 0;
  // The schema version the database records, and that version set by hand.
  virtual int schema_version() = 0;
  virtual void set_schema_version(int version) = 0;
  // The version this build writes.
  virtual int current_version() const = 0;
};

// Makes the backend for one test (named after it).
struct BackendFactory {
  std::string name;
  std::function<std::unique_ptr<StoreBackend>(const std::string& test_name)> make;
  friend void PrintTo(const BackendFactory& f, std::ostream* os) { *os << f.name; }
};

class JobStoreContract : public ::testing::TestWithParam<BackendFactory> {
 protected:
  void SetUp() override {
    backend_ = GetParam().make(::testing::UnitTest::GetInstance()->current_test_info()->name());
  }
  void TearDown() override { backend_.reset(); }
  std::unique_ptr<JobStore> open() { return backend_->open(); }
  StoreBackend& backend() { return *backend_; }

 private:
  std::unique_ptr<StoreBackend> backend_;
};

inline JobRecord make_job(const std::string& id, int priority = 50,
                          const std::string& device = "any", const std::string& key = "") {
  JobRecord j;
  j.id = id;
  j.priority = priority;
  j.created_at = utc_now();
  j.spec = parse_spec({{"outputs", {"normal"}}, {"priority", priority}});
  j.plan = plan_bake(j.spec);
  j.device_constraint = device;
  j.input = {{"filename", id + ".png"}, {"width", 8}, {"height", 8}};
  j.idempotency_key = key;
  j.request_hash = "hash-of-" + id;
  return j;
}

}  // namespace hbake::store
