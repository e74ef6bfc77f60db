// The checks on `hbaked serve`'s options (service/serve_config.hpp): every rule refuses with
// ErrorCode::invalid_option, its message naming the flag and its field the flag without dashes;
// a valid set comes back typed. No daemon, no device, no file.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "common/error.hpp"
#include "service/serve_config.hpp"

namespace hbake::service {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using List = std::vector<std::string>;

constexpr const char* kFarm = "postgresql://hbake@db.example:5432/hbake";
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(ServeConfigTest, TheDefaultsAreValid) {
  const ServeConfig c = validate(ServeOptions{});
  EXPECT_EQ(c.listen, "127.0.0.1:8080");
  EXPECT_EQ(c.host, "127.0.0.1");
  EXPECT_EQ(c.port, 8080);
  EXPECT_TRUE(c.loopback);
  EXPECT_EQ(c.data_dir, std::filesystem::path("./var"));
  EXPECT_EQ(c.port_file, std::filesystem::path("./var") / "hbaked.port");
  EXPECT_EQ(c.store, "sqlite");
  EXPECT_FALSE(c.shared_store);
  EXPECT_TRUE(c.role == Role::all);
  EXPECT_TRUE(c.auth == Auth::none);
  EXPECT_EQ(c.devices, List{"all"});
  EXPECT_TRUE(c.tls.cert.empty() && c.tls.key.empty());
  EXPECT_EQ(c.max_queue, 1000);
  EXPECT_EQ(c.max_upload_mb, 256);
  EXPECT_EQ(c.max_pixels, std::int64_t{1} << 26);
  EXPECT_EQ(c.handlers(), 8 + 32);
  EXPECT_EQ(c.max_uploads_in_flight_mb, 1024);
  EXPECT_EQ(c.front.header_timeout, seconds(10));
  EXPECT_EQ(c.front.idle_timeout, seconds(5));
  EXPECT_EQ(c.front.min_body_bytes_per_second, 16u * 1024);
  EXPECT_EQ(c.front.min_send_bytes_per_second, 16u * 1024);
  EXPECT_EQ(c.front.max_connections_per_ip, 512);
  EXPECT_EQ(c.front.max_requests_per_credential, 64);
  EXPECT_EQ(c.lease.heartbeat, milliseconds(2000));
  EXPECT_EQ(c.lease.lease, milliseconds(10000));
  EXPECT_EQ(c.lease.max_attempts, 3);
  EXPECT_EQ(c.drain, seconds(10));
  EXPECT_FALSE(c.retain);  // kept forever
  EXPECT_TRUE(c.log_format == LogFormat::text);
  EXPECT_TRUE(c.log_level == LogLevel::info);
}

TEST(ServeConfigTest, AValidSetComesBackTyped) {
  ServeOptions o;
  o.listen = "0.0.0.0:0";
  o.auth = "token";  // a listen other machines reach needs tokens
  o.data_dir = "/srv/hbake";
  o.store = kFarm;
  o.port_file = "/run/hbaked/api.port";
  o.role = "api";  // leaves --devices at "all": it runs none
  o.tls_cert = "/etc/hbake/cert.pem";
  o.tls_key = "/etc/hbake/key.pem";
  o.max_queue = 5;
  o.max_upload_mb = 2;
  o.max_pixels = 1 << 20;
  o.threads = 3;
  o.max_streams = 4;
  o.tenant_max_queued = 6;
  o.tenant_submissions_per_minute = 7;
  o.max_uploads_in_flight_mb = 9;
  o.header_timeout_seconds = 11;
  o.idle_timeout_seconds = 12;
  o.min_body_kib_per_second = 0;
  o.min_send_kib_per_second = 3;
  o.max_connections_per_ip = 0;
  o.max_requests_per_token = 13;
  o.heartbeat_seconds = 0.25;
  o.lease_seconds = 1.5;
  o.max_attempts = 5;
  o.drain_seconds = 0;
  o.retain_hours = 2;
  o.log_format = "json";
  o.log_level = "warn";
  const ServeConfig c = validate(o);
  EXPECT_EQ(c.host, "0.0.0.0");
  EXPECT_EQ(c.port, 0);
  EXPECT_FALSE(c.loopback);
  EXPECT_TRUE(c.auth == Auth::token);
  EXPECT_TRUE(c.role == Role::api);
  EXPECT_EQ(c.devices, List{"none"});
  EXPECT_EQ(c.store, kFarm);
  EXPECT_TRUE(c.shared_store);
  EXPECT_EQ(c.data_dir, std::filesystem::path("/srv/hbake"));
  EXPECT_EQ(c.port_file, std::filesystem::path("/run/hbaked/api.port"));
  EXPECT_EQ(c.tls.cert, "/etc/hbake/cert.pem");
  EXPECT_EQ(c.tls.key, "/etc/hbake/key.pem");
  EXPECT_EQ(c.max_queue, 5);
  EXPECT_EQ(c.max_upload_mb, 2);
  EXPECT_EQ(c.max_pixels, 1 << 20);
  EXPECT_EQ(c.threads, 3);
  EXPECT_EQ(c.max_streams, 4);
  EXPECT_EQ(c.handlers(), 7);
  EXPECT_EQ(c.tenant_max_queued, 6);
  EXPECT_EQ(c.tenant_submissions_per_minute, 7);
  EXPECT_EQ(c.max_uploads_in_flight_mb, 9);
  EXPECT_EQ(c.front.header_timeout, seconds(11));
  EXPECT_EQ(c.front.idle_timeout, seconds(12));
  EXPECT_EQ(c.front.min_body_bytes_per_second, 0u);
  EXPECT_EQ(c.front.min_send_bytes_per_second, 3u * 1024);
  EXPECT_EQ(c.front.max_connections_per_ip, 0);
  EXPECT_EQ(c.front.max_requests_per_credential, 13);
  EXPECT_EQ(c.lease.heartbeat, milliseconds(250));
  EXPECT_EQ(c.lease.lease, milliseconds(1500));
  EXPECT_EQ(c.lease.max_attempts, 5);
  EXPECT_EQ(c.drain, seconds(0));
  ASSERT_TRUE(c.retain);
  EXPECT_EQ(*c.retain, milliseconds(2 * 3600 * 1000));
  EXPECT_TRUE(c.log_format == LogFormat::json);
  EXPECT_TRUE(c.log_level == LogLevel::warn);
}

TEST(ServeConfigTest, AWorkerKeepsItsDevicesAndAnIPv6LoopbackListens) {
  ServeOptions o;
  o.listen = "[::1]:8443";
  o.store = "postgres://hbake@db/hbake";  // the short scheme names a farm's database too
  o.role = "worker";
  o.devices = {"cpu", "pocl:1"};
  const ServeConfig c = validate(o);
  EXPECT_TRUE(c.role == Role::worker);
  EXPECT_EQ(c.devices, (List{"cpu", "pocl:1"}));
  EXPECT_EQ(c.host, "[::1]");
  EXPECT_EQ(c.port, 8443);
  EXPECT_TRUE(c.loopback);
  EXPECT_TRUE(c.shared_store);
  o.store = "";  // the default store, spelt empty
  o.role = "all";
  EXPECT_EQ(validate(o).store, "sqlite");
}

// Nothing is created: a refused daemon leaves no data dir behind.
TEST(ServeConfigTest, ValidatingTouchesNoFile) {
  const auto dir = std::filesystem::temp_directory_path() / "hbake-serve-config-never-made";
  std::filesystem::remove_all(dir);
  ServeOptions o;
  o.data_dir = dir.string();
  validate(o);
  o.role = "boss";
  EXPECT_THROW(validate(o), Error);
  EXPECT_FALSE(std::filesystem::exists(dir));
}

struct Refusal {
  const char* what;
  std::function<void(ServeOptions&)> set;
  std::string field;    // the flag without its dashes
  std::string message;  // a part of the message
};

TEST(ServeConfigTest, EveryRuleRefusesNamingItsFlag) {
  const std::vector<Refusal> refusals = {
      {"no colon", [](auto& o) { o.listen = "localhost8080"; }, "listen",
       "--listen wants host:port, got 'localhost8080'"},
      {"a named port", [](auto& o) { o.listen = "127.0.0.1:http"; }, "listen",
       "--listen: bad port in '127.0.0.1:http'"},
      {"no port", [](auto& o) { o.listen = "127.0.0.1:"; }, "listen", "bad port"},
      {"a port past 65535", [](auto& o) { o.listen = "127.0.0.1:65536"; }, "listen", "bad port"},
      {"a negative port", [](auto& o) { o.listen = "127.0.0.1:-1"; }, "listen", "bad port"},
      {"junk after the port", [](auto& o) { o.listen = "127.0.0.1:80x"; }, "listen", "bad port"},
      {"an unknown auth", [](auto& o) { o.auth = "basic"; }, "auth",
       "--auth is none or token, not 'basic'"},
      {"no tokens on a public listen", [](auto& o) { o.listen = "0.0.0.0:8080"; }, "listen",
       "--auth none would let anyone there submit"},
      {"no tokens on every interface", [](auto& o) { o.listen = ":8080"; }, "listen",
       "add --auth token"},
      {"a certificate without its key", [](auto& o) { o.tls_cert = "cert.pem"; }, "tls-key",
       "TLS needs both --tls-cert and --tls-key"},
      {"a key without its certificate", [](auto& o) { o.tls_key = "key.pem"; }, "tls-cert",
       "--tls-cert is missing"},
      {"no data dir", [](auto& o) { o.data_dir = ""; }, "data-dir", "--data-dir is empty"},
      {"an unknown store", [](auto& o) { o.store = "mysql://db/hbake"; }, "store",
       "--store is sqlite (DATA/jobs.sqlite, the default) or a PostgreSQL URL"},
      {"an unknown role", [](auto& o) { o.role = "boss"; }, "role",
       "--role is all, api or worker, not 'boss'"},
      {"an API daemon given devices",
       [](auto& o) {
         o.role = "api";
         o.store = kFarm;
         o.devices = {"cpu"};
       },
       "role", "--role api runs no device: leave out --devices (or use --role all)"},
      {"a worker without devices",
       [](auto& o) {
         o.role = "worker";
         o.store = kFarm;
         o.devices = {"none"};
       },
       "role", "--role worker with --devices none would do nothing"},
      {"an API daemon alone", [](auto& o) { o.role = "api"; }, "role",
       "--role api is for a farm: it needs a store the daemons share"},
      {"a worker alone", [](auto& o) { o.role = "worker"; }, "role", "--role worker is for a farm"},
      {"no device", [](auto& o) { o.devices = {}; }, "devices", "--devices is empty"},
      {"all in a list",
       [](auto& o) {
         o.devices = {"all", "cpu"};
       },
       "devices", "--devices all stands alone"},
      {"none in a list",
       [](auto& o) {
         o.devices = {"cpu", "none"};
       },
       "devices", "--devices none stands alone"},
      {"a negative queue", [](auto& o) { o.max_queue = -1; }, "max-queue", "at least 0"},
      {"a negative upload", [](auto& o) { o.max_upload_mb = -1; }, "max-upload-mb", "at least 0"},
      {"no pixels", [](auto& o) { o.max_pixels = 0; }, "max-pixels", "at least 1"},
      {"no request thread", [](auto& o) { o.threads = 0; }, "threads", "1 to 100000"},
      {"a negative stream count", [](auto& o) { o.max_streams = -1; }, "max-streams",
       "0 to 100000"},
      {"a negative tenant queue", [](auto& o) { o.tenant_max_queued = -1; }, "tenant-max-queued",
       "at least 0"},
      {"a negative tenant rate", [](auto& o) { o.tenant_submissions_per_minute = -1; },
       "tenant-rate", "at least 0"},
      {"no upload in flight", [](auto& o) { o.max_uploads_in_flight_mb = 0; },
       "max-uploads-in-flight-mb", "at least 1"},
      {"no header time", [](auto& o) { o.header_timeout_seconds = 0; }, "header-timeout",
       "1 to 3600"},
      {"an hour and more for headers", [](auto& o) { o.header_timeout_seconds = 3601; },
       "header-timeout", "1 to 3600"},
      {"no idle time", [](auto& o) { o.idle_timeout_seconds = 0; }, "idle-timeout", "1 to 3600"},
      {"a negative body rate", [](auto& o) { o.min_body_kib_per_second = -1; }, "min-body-rate",
       "0 to 1048576"},
      {"a negative send rate", [](auto& o) { o.min_send_kib_per_second = -1; }, "min-send-rate",
       "0 to 1048576"},
      {"a negative cap per address", [](auto& o) { o.max_connections_per_ip = -1; },
       "max-connections-per-ip", "0 to 1048576"},
      {"a negative cap per token", [](auto& o) { o.max_requests_per_token = -2; },
       "max-requests-per-token", "0 to 1048576"},
      {"a heartbeat under 10 ms", [](auto& o) { o.heartbeat_seconds = 0.001; }, "heartbeat-seconds",
       "--heartbeat-seconds must be at least 0.01"},
      {"a heartbeat that is no number", [](auto& o) { o.heartbeat_seconds = kNan; },
       "heartbeat-seconds", "0 to 1e9 seconds"},
      {"a lease under two heartbeats", [](auto& o) { o.lease_seconds = 3.9; }, "lease-seconds",
       "--lease-seconds must be at least twice --heartbeat-seconds (2), not 3.9"},
      {"an endless lease", [](auto& o) { o.lease_seconds = kInf; }, "lease-seconds",
       "0 to 1e9 seconds"},
      {"no attempt", [](auto& o) { o.max_attempts = 0; }, "max-attempts",
       "--max-attempts must be at least 1, not 0"},
      {"a negative drain", [](auto& o) { o.drain_seconds = -1; }, "drain-seconds", "at least 0"},
      {"a negative retention", [](auto& o) { o.retain_hours = -1; }, "retain-hours", "0 to 1e6"},
      {"a retention past 1e6 hours", [](auto& o) { o.retain_hours = 2e6; }, "retain-hours",
       "0 to 1e6"},
      {"a retention that is no number", [](auto& o) { o.retain_hours = kNan; }, "retain-hours",
       "0 to 1e6"},
      {"an unknown log format", [](auto& o) { o.log_format = "xml"; }, "log-format",
       "--log-format is text or json, not 'xml'"},
      {"an unknown log level", [](auto& o) { o.log_level = "debug"; }, "log-level",
       "--log-level is error, warn or info, not 'debug'"},
  };
  for (const Refusal& r : refusals) {
    ServeOptions o;
    r.set(o);
    try {
      validate(o);
      ADD_FAILURE() << r.what << ": accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::invalid_option) << r.what << ": " << e.what();
      EXPECT_STREQ(error_code_name(e.code()), "invalid_option");
      EXPECT_EQ(e.field(), r.field) << r.what << ": " << e.what();
      EXPECT_NE(std::string(e.what()).find("--" + r.field), std::string::npos)
          << r.what << ": the message names no --" << r.field << ": " << e.what();
      EXPECT_NE(std::string(e.what()).find(r.message), std::string::npos)
          << r.what << ": " << e.what();
    }
  }
}

}  // namespace
}  // namespace hbake::service
