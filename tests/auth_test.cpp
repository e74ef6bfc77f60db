// Tokens, scopes and tenants (server/service/auth.hpp): the token store and limiter directly, then
// the real daemon with --auth token: the whole matrix of who may do what, revocation, per-tenant
// limits, the loopback rule, HTTPS with the client binary.
#include "service/auth.hpp"

#include <gtest/gtest.h>
#include <httplib.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "common/error.hpp"
#include "daemon_fixture.hpp"
#include "raw_http.hpp"

namespace hbake::service {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
using namespace std::chrono_literals;

const std::string kRocks = std::string(HBAKE_EXAMPLES) + "/rocks.png";

using test::read_file;

struct Shell {
  int status = -1;
  std::string out;  // stdout and stderr together
};

// A command line through the shell, with its output.
Shell run(const std::string& cmd) {
  Shell r;
  FILE* p = ::popen(("{ " + cmd + "; } 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

class AuthTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("hbake-auth-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "var");
  }
  void TearDown() override {
    daemon_.reset();
    fs::remove_all(dir_);
  }
  fs::path data() const { return dir_ / "var"; }

  // `hbaked token create`, as an operator runs it; returns the printed token.
  std::string create_token(const std::string& name, const std::string& scope,
                           const std::string& tenant = "") {
    const Shell r = run(std::string(HBAKE_HBAKED) + " token create --data-dir " + data().string() +
                        " --name " + name + " --scope " + scope +
                        (tenant.empty() ? "" : " --tenant " + tenant) + " 2>/dev/null");
    EXPECT_EQ(r.status, 0) << r.out;
    std::string token = r.out;
    while (!token.empty() && (token.back() == '\n' || token.back() == '\r')) token.pop_back();
    return token;
  }
  test::Daemon& start(std::vector<std::string> args = {}, bool tls = false) {
    args.insert(args.begin(), {"--auth", "token"});
    daemon_ = std::make_unique<test::Daemon>(data(), std::move(args));
    if (!tls) {
      EXPECT_TRUE(daemon_->wait_live());
    }
    return *daemon_;
  }
  httplib::Headers bearer(const std::string& token) const {
    return {{"Authorization", "Bearer " + token}};
  }
  httplib::Result submit(const std::string& token, const httplib::Headers& extra = {}) {
    auto c = daemon_->client();
    httplib::Headers h = bearer(token);
    h.insert(extra.begin(), extra.end());
    static const std::string image = read_file(kRocks);
    httplib::MultipartFormDataItems items = {
        {"spec", json({{"outputs", {"ao"}}, {"quality", "draft"}}).dump(), "", "application/json"},
        {"height", image, "rocks.png", "image/png"}};
    return c.Post("/v1/jobs", h, items);
  }
  int status_of(const std::string& method, const std::string& path, const std::string& token) {
    auto c = daemon_->client();
    const httplib::Headers h = token.empty() ? httplib::Headers{} : bearer(token);
    httplib::Result r = method == "GET"      ? c.Get(path.c_str(), h)
                        : method == "DELETE" ? c.Delete(path.c_str(), h)
                                             : c.Post(path.c_str(), h, "", "text/plain");
    return r ? r->status : -1;
  }
  json wait_final(const std::string& id, const std::string& token) {
    auto c = daemon_->client();
    for (int i = 0; i < 1200; ++i) {
      auto r = c.Get(("/v1/jobs/" + id).c_str(), bearer(token));
      if (r && r->status == 200) {
        const json j = json::parse(r->body);
        const std::string s = j["state"];
        if (s == "succeeded" || s == "failed" || s == "canceled") return j;
      }
      std::this_thread::sleep_for(50ms);
    }
    return {};
  }

  fs::path dir_;
  std::unique_ptr<test::Daemon> daemon_;
};

TEST_F(AuthTest, TokenStoreKeepsOnlyHashesAndRevokes) {
  TokenStore store(data());
  const std::string token = store.create("ci-farm", "studio-a", Scope::submit);
  EXPECT_EQ(token.rfind("hbk_", 0), 0u);
  EXPECT_EQ(token.size(), 4u + 48u);
  const auto who = store.authenticate(token);
  ASSERT_TRUE(who);
  EXPECT_EQ(who->token_name, "ci-farm");
  EXPECT_EQ(who->tenant, "studio-a");
  EXPECT_EQ(who->scope, Scope::submit);
  EXPECT_FALSE(store.authenticate(token + "x"));
  EXPECT_FALSE(store.authenticate(""));
  // The database never holds the token itself.
  const std::string db =
      read_file(data() / "tokens.sqlite") + read_file(data() / "tokens.sqlite-wal");
  EXPECT_EQ(db.find(token.substr(4)), std::string::npos);
  // One valid token per name; a revoked name may be reused.
  EXPECT_THROW(store.create("ci-farm", "studio-a", Scope::read), Error);
  EXPECT_THROW(store.create("bad name", "t", Scope::read), Error);
  EXPECT_THROW(store.create("ok", "bad/tenant", Scope::read), Error);
  EXPECT_TRUE(store.revoke("ci-farm"));
  EXPECT_FALSE(store.authenticate(token));
  EXPECT_FALSE(store.revoke("ci-farm"));
  const std::string again = store.create("ci-farm", "studio-a", Scope::read);
  const auto listed = store.list();
  ASSERT_EQ(listed.size(), 2u);
  EXPECT_FALSE(listed[0].revoked_at.empty());
  EXPECT_TRUE(listed[1].revoked_at.empty());
  // By id (the hash prefix `token list` shows) as well as by name.
  EXPECT_TRUE(store.revoke(listed[1].id));
  EXPECT_FALSE(store.authenticate(again));
  EXPECT_EQ(store.count_valid(), 0);
}

// The README's farm creates its first token before the first serve: the data dir does not exist
// yet, and `token create` makes it (as serve does), and the daemon started on it knows the token.
TEST_F(AuthTest, TokenCreateMakesAMissingDataDir) {
  fs::remove_all(data());
  const std::string token = create_token("first", "submit");
  EXPECT_EQ(token.rfind("hbk_", 0), 0u) << token;
  EXPECT_TRUE(fs::exists(data() / "tokens.sqlite"));
  start();
  EXPECT_EQ(status_of("GET", "/v1/jobs", token), 200);
  EXPECT_EQ(status_of("GET", "/v1/jobs", "hbk_not_a_token"), 401);
}

TEST(TenantLimiter, AllowsTheRateThenSaysHowLongToWait) {
  TenantLimiter limiter(3, 0);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(limiter.take_submission("a"), 0) << i;
  const int wait = limiter.take_submission("a");
  EXPECT_GE(wait, 1);
  EXPECT_LE(wait, 20);                         // one more every 20 s at 3 a minute
  EXPECT_EQ(limiter.take_submission("b"), 0);  // tenants do not share an allowance
  TenantLimiter unlimited(0, 0);
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(unlimited.take_submission("a"), 0);
}

// Every route, every kind of caller: what each may see and do.
TEST_F(AuthTest, WhoMayDoWhat) {
  const std::string alice = create_token("alice", "submit", "studio-a");
  const std::string viewer = create_token("viewer", "read", "studio-a");
  const std::string bob = create_token("bob", "submit", "studio-b");
  const std::string admin = create_token("ops", "admin");
  start();
  auto r = submit(alice);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  const std::string id = json::parse(r->body)["id"];
  EXPECT_EQ(json::parse(r->body)["tenant"], "studio-a");
  const std::string job = "/v1/jobs/" + id;

  // Without a token (or with a bad one): 401 everywhere under /v1 and on /metrics.
  for (const std::string& t : {std::string(), std::string("hbk_0000"), alice + "0"}) {
    for (const char* path : {"/v1/jobs", "/v1/devices", "/v1/openapi.json", "/metrics"})
      EXPECT_EQ(status_of("GET", path, t), 401) << path << " token '" << t << "'";
    EXPECT_EQ(status_of("GET", job, t), 401);
    EXPECT_EQ(status_of("DELETE", job, t), 401);
    EXPECT_EQ(status_of("GET", job + "/events", t), 401);
    EXPECT_EQ(status_of("GET", job + "/outputs/ao.exr", t), 401);
  }
  auto c = daemon_->client();
  auto unauth = c.Get("/v1/jobs");
  ASSERT_TRUE(unauth);
  EXPECT_EQ(unauth->get_header_value("WWW-Authenticate"), "Bearer realm=\"hbake\"");
  EXPECT_EQ(json::parse(unauth->body)["error"]["code"], "unauthorized");
  // Health stays open.
  EXPECT_EQ(status_of("GET", "/livez", ""), 200);
  EXPECT_NE(status_of("GET", "/readyz", ""), 401);

  // The submitter's tenant sees it; a read token may look but not submit or cancel.
  const json done = wait_final(id, alice);
  EXPECT_EQ(done["state"], "succeeded");
  EXPECT_EQ(status_of("GET", job, viewer), 200);
  EXPECT_EQ(status_of("GET", job + "/outputs/ao.exr", viewer), 200);
  EXPECT_EQ(status_of("GET", "/metrics", viewer), 200);
  auto refused = submit(viewer);
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 403);
  EXPECT_EQ(json::parse(refused->body)["error"]["code"], "forbidden");
  EXPECT_EQ(status_of("DELETE", job, viewer), 403);

  // Another tenant: the job does not exist.
  for (const std::string& path : {job, job + "/events", job + "/outputs/ao.exr"})
    EXPECT_EQ(status_of("GET", path, bob), 404) << path;
  EXPECT_EQ(status_of("DELETE", job, bob), 404);
  auto listed = c.Get("/v1/jobs", bearer(bob));
  ASSERT_TRUE(listed);
  EXPECT_TRUE(json::parse(listed->body)["jobs"].empty());

  // Admin sees every tenant.
  auto r2 = submit(bob);
  ASSERT_TRUE(r2);
  ASSERT_EQ(r2->status, 202);
  auto all = c.Get("/v1/jobs", bearer(admin));
  ASSERT_TRUE(all);
  EXPECT_EQ(json::parse(all->body)["jobs"].size(), 2u);
  EXPECT_EQ(status_of("GET", job, admin), 200);
  auto mine = c.Get("/v1/jobs", bearer(alice));
  ASSERT_TRUE(mine);
  ASSERT_EQ(json::parse(mine->body)["jobs"].size(), 1u);
  EXPECT_EQ(json::parse(mine->body)["jobs"][0]["id"], id);
}

TEST_F(AuthTest, IdempotencyKeysBelongToTheirTenant) {
  const std::string alice = create_token("alice", "submit", "studio-a");
  const std::string bob = create_token("bob", "submit", "studio-b");
  start();
  const httplib::Headers key = {{"Idempotency-Key", "nightly-42"}};
  auto a = submit(alice, key);
  auto b = submit(bob, key);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->status, 202);
  EXPECT_EQ(b->status, 202);  // not alice's job replayed to bob
  EXPECT_NE(json::parse(a->body)["id"], json::parse(b->body)["id"]);
  auto again = submit(alice, key);
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 200);
  EXPECT_EQ(json::parse(again->body)["id"], json::parse(a->body)["id"]);
}

// `hbaked token revoke` from another process takes effect on the running daemon within seconds.
TEST_F(AuthTest, RevocationReachesTheRunningDaemon) {
  const std::string alice = create_token("alice", "read", "studio-a");
  start();
  EXPECT_EQ(status_of("GET", "/v1/jobs", alice), 200);
  const Shell revoked =
      run(std::string(HBAKE_HBAKED) + " token revoke --data-dir " + data().string() + " alice");
  ASSERT_EQ(revoked.status, 0) << revoked.out;
  int status = 200;
  for (int i = 0; i < 100 && status == 200; ++i) {
    std::this_thread::sleep_for(100ms);
    status = status_of("GET", "/v1/jobs", alice);
  }
  EXPECT_EQ(status, 401);
  const Shell list = run(std::string(HBAKE_HBAKED) + " token list --json --data-dir " +
                         data().string() + " 2>/dev/null");
  ASSERT_EQ(list.status, 0);
  const json tokens = json::parse(list.out);
  ASSERT_EQ(tokens.size(), 1u);
  EXPECT_EQ(tokens[0]["name"], "alice");
  EXPECT_FALSE(tokens[0]["revoked_at"].is_null());
}

TEST_F(AuthTest, TenantLimitsAnswer429WithRetryAfter) {
  const std::string alice = create_token("alice", "submit", "studio-a");
  const std::string bob = create_token("bob", "submit", "studio-b");
  start({"--tenant-rate", "2"});
  for (int i = 0; i < 2; ++i) {
    auto r = submit(alice);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 202) << i;
  }
  auto over = submit(alice);
  ASSERT_TRUE(over);
  EXPECT_EQ(over->status, 429);
  EXPECT_EQ(json::parse(over->body)["error"]["code"], "rate_limited");
  EXPECT_GE(std::atoi(over->get_header_value("Retry-After").c_str()), 1);
  auto other = submit(bob);
  ASSERT_TRUE(other);
  EXPECT_EQ(other->status, 202);
}

TEST_F(AuthTest, TenantQueueLimit) {
  const std::string alice = create_token("alice", "submit", "studio-a");
  const std::string bob = create_token("bob", "submit", "studio-b");
  start({"--tenant-max-queued", "1"});
  auto c = daemon_->client();
  // Bob's long job keeps the only worker busy, so the next ones stay queued.
  httplib::MultipartFormDataItems slow = {
      {"spec",
       json({{"outputs", {"shadowed_normal"}},
             {"quality", "custom"},
             {"horizon", {{"algorithm", "march"}, {"directions", 2048}, {"steps", 256}}}})
           .dump(),
       "", "application/json"},
      {"height", read_file(kRocks), "rocks.png", "image/png"}};
  auto blocker = c.Post("/v1/jobs", bearer(bob), slow);
  ASSERT_TRUE(blocker);
  ASSERT_EQ(blocker->status, 202) << blocker->body;
  const std::string blocker_id = json::parse(blocker->body)["id"];
  for (int i = 0; i < 200; ++i) {
    auto j = c.Get(("/v1/jobs/" + blocker_id).c_str(), bearer(bob));
    if (j && json::parse(j->body)["state"] == "running") break;
    std::this_thread::sleep_for(50ms);
  }
  auto first = submit(alice);
  ASSERT_TRUE(first);
  EXPECT_EQ(first->status, 202);
  auto second = submit(alice);
  ASSERT_TRUE(second);
  EXPECT_EQ(second->status, 429);
  EXPECT_EQ(json::parse(second->body)["error"]["code"], "tenant_queue_full");
  EXPECT_FALSE(second->get_header_value("Retry-After").empty());
  auto bobs = submit(bob);  // bob has nothing queued
  ASSERT_TRUE(bobs);
  EXPECT_EQ(bobs->status, 202);
  c.Delete(("/v1/jobs/" + blocker_id).c_str(), bearer(bob));
}

TEST_F(AuthTest, OnlyLoopbackListensWithoutTokens) {
  const Shell refused =
      run(std::string(HBAKE_HBAKED) + " serve --listen 0.0.0.0:0 --data-dir " + data().string());
  EXPECT_EQ(refused.status, 2) << refused.out;
  EXPECT_NE(refused.out.find("--auth token"), std::string::npos) << refused.out;
  EXPECT_FALSE(fs::exists(data() / "hbaked.port"));  // it never listened
  const Shell refused6 =
      run(std::string(HBAKE_HBAKED) + " serve --listen [::]:0 --data-dir " + data().string());
  EXPECT_EQ(refused6.status, 2) << refused6.out;
}

// Bodies being received at once are bounded; a cut-off upload gives its share back.
// Only the token is the credential: anything after it refuses the request. A raw NUL in the
// header is refused by the front (400, like any control byte in a field); the library decodes
// %XX in header values, so "%00junk" reaches the API as a NUL and junk behind the token: 401.
TEST_F(AuthTest, ATokenWithAnythingAfterItIsRefused) {
  const std::string alice = create_token("alice", "read", "studio-a");
  start();
  auto status = [&](const std::string& authorization) {
    return test::exchange(daemon_->port(), "GET /v1/jobs HTTP/1.1\r\nHost: x\r\nAuthorization: " +
                                               authorization + "\r\n\r\n")
        .status;
  };
  EXPECT_EQ(status("Bearer " + alice), 200);
  EXPECT_EQ(status("bearer " + alice), 200);  // the scheme is case-insensitive
  EXPECT_EQ(status("Bearer " + alice + std::string(1, '\0') + "junk"), 400);
  for (const std::string after : {"%00junk", "%00", " junk", "%20junk", ",x", "=x"})
    EXPECT_EQ(status("Bearer " + alice + after), 401) << after;
  EXPECT_EQ(status("Bearer " + alice.substr(0, alice.size() - 1)), 401);
}

TEST_F(AuthTest, UploadBytesInFlightAreBounded) {
  const std::string alice = create_token("alice", "submit", "studio-a");
  start({"--max-uploads-in-flight-mb", "1", "--min-body-rate", "0"});
  auto open_upload = [&](std::size_t length) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(daemon_->port()));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    const std::string head = "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + alice +
                             "\r\nContent-Type: multipart/form-data; boundary=b\r\n"
                             "Content-Length: " +
                             std::to_string(length) + "\r\n\r\n--b\r\n";
    ::send(fd, head.data(), head.size(), MSG_NOSIGNAL);
    return fd;
  };
  const int held = open_upload(700 * 1024);  // holds 700 KiB of the 1 MiB
  std::this_thread::sleep_for(300ms);
  const int second = open_upload(700 * 1024);
  timeval tv{5, 0};
  ::setsockopt(second, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  char buf[2048] = {};
  const ssize_t n = ::recv(second, buf, sizeof buf - 1, 0);
  ASSERT_GT(n, 0);
  const std::string answer(buf, static_cast<std::size_t>(n));
  EXPECT_EQ(answer.rfind("HTTP/1.1 503", 0), 0u) << answer;
  EXPECT_NE(answer.find("Retry-After"), std::string::npos);
  ::close(second);
  ::close(held);  // abandoned: its reservation must come back
  int status = 503;
  for (int i = 0; i < 50 && status == 503; ++i) {
    std::this_thread::sleep_for(100ms);
    auto r = submit(alice);
    status = r ? r->status : -1;
  }
  EXPECT_EQ(status, 202);
}

// HTTPS end to end: the daemon with a certificate, the client binary verifying it.
TEST_F(AuthTest, HttpsWithTheClient) {
  const std::string cert = (dir_ / "cert.pem").string(), key = (dir_ / "key.pem").string();
  const Shell made =
      run("openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2 "
          "-subj /CN=localhost -addext subjectAltName=IP:127.0.0.1,DNS:localhost -keyout " +
          key + " -out " + cert);
  ASSERT_EQ(made.status, 0) << made.out;
  const std::string alice = create_token("alice", "submit", "studio-a");
  start({"--tls-cert", cert, "--tls-key", key}, true);
  httplib::SSLClient probe("127.0.0.1", daemon_->port());
  probe.set_ca_cert_path(cert.c_str());
  bool live = false;
  for (int i = 0; i < 200 && !live; ++i) {
    auto r = probe.Get("/livez");
    live = r && r->status == 200;
    if (!live) std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(live);
  const std::string server = "https://127.0.0.1:" + std::to_string(daemon_->port());
  const std::string out = (dir_ / "out").string();
  const Shell baked =
      run(std::string(HBAKE_CLIENT) + " --server " + server + " --ca-cert " + cert + " --token " +
          alice + " submit " + kRocks + " --outputs ao --quality draft --wait --out " + out);
  EXPECT_EQ(baked.status, 0) << baked.out;
  EXPECT_TRUE(fs::exists(fs::path(out) / "ao.exr")) << baked.out;
  // Without the CA the certificate is not trusted; without the token the server says 401.
  const Shell untrusted =
      run(std::string(HBAKE_CLIENT) + " --server " + server + " --token " + alice + " list");
  EXPECT_EQ(untrusted.status, 3) << untrusted.out;
  const Shell anonymous =
      run(std::string(HBAKE_CLIENT) + " --server " + server + " --ca-cert " + cert + " list");
  EXPECT_EQ(anonymous.status, 2) << anonymous.out;
  EXPECT_NE(anonymous.out.find("Authorization: Bearer"), std::string::npos) << anonymous.out;
}

// A self-signed certificate for 127.0.0.1 with common name `cn`, written to cert and key.
Shell make_certificate(const std::string& cn, const std::string& cert, const std::string& key) {
  return run(
      "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2 "
      "-subj /CN=" +
      cn + " -addext subjectAltName=IP:127.0.0.1 -keyout " + key + " -out " + cert + " 2>&1");
}

// Whether a new HTTPS connection to the daemon verifies against `ca` and is answered.
bool answers_trusting(int port, const std::string& ca) {
  httplib::SSLClient c("127.0.0.1", port);
  c.set_ca_cert_path(ca.c_str());
  c.set_connection_timeout(5s);
  auto r = c.Get("/livez");
  return r && r->status == 200;
}

// Certificate rotation (docs/deploy.md): SIGHUP loads the files again. A pair that does not load
// leaves the current certificate serving; a renewed pair is presented to new connections, while
// a connection made before keeps working.
TEST_F(AuthTest, SighupReloadsTheCertificate) {
  const std::string cert = (dir_ / "cert.pem").string(), key = (dir_ / "key.pem").string();
  const std::string old_ca = (dir_ / "old.pem").string();
  const std::string next_cert = (dir_ / "next-cert.pem").string();
  const std::string next_key = (dir_ / "next-key.pem").string();
  ASSERT_EQ(make_certificate("hbake-old", cert, key).status, 0);
  fs::copy_file(cert, old_ca);
  ASSERT_EQ(make_certificate("hbake-new", next_cert, next_key).status, 0);
  test::Daemon& d = start({"--tls-cert", cert, "--tls-key", key, "--idle-timeout", "120"}, true);
  ASSERT_TRUE(answers_trusting(d.port(), old_ca));
  httplib::SSLClient kept("127.0.0.1", d.port());
  kept.set_ca_cert_path(old_ca.c_str());
  kept.set_keep_alive(true);
  auto first = kept.Get("/livez");
  ASSERT_TRUE(first && first->status == 200);

  // A half-written certificate: refused, the old one stays.
  { std::ofstream(cert, std::ios::trunc) << "-----BEGIN CERTIFICATE-----\ntruncated\n"; }
  ASSERT_EQ(::kill(d.pid(), SIGHUP), 0);
  std::this_thread::sleep_for(500ms);
  EXPECT_TRUE(answers_trusting(d.port(), old_ca));
  EXPECT_FALSE(answers_trusting(d.port(), next_cert));

  // The renewed pair, moved into place as a certificate tool does.
  fs::rename(next_key, key);
  fs::rename(next_cert, cert);
  ASSERT_EQ(::kill(d.pid(), SIGHUP), 0);
  bool renewed = false;
  for (int i = 0; i < 100 && !renewed; ++i) {
    renewed = answers_trusting(d.port(), cert);
    if (!renewed) std::this_thread::sleep_for(50ms);
  }
  EXPECT_TRUE(renewed);
  EXPECT_FALSE(answers_trusting(d.port(), old_ca));
  auto again = kept.Get("/livez");
  EXPECT_TRUE(again && again->status == 200);
  EXPECT_EQ(d.terminate(), 0);  // SIGHUP did not end the daemon
}

}  // namespace
}  // namespace hbake::service
