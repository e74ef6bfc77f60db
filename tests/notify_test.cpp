// Webhooks (service/notifier.hpp): which URLs a job may name, the signature, and the real
// daemon calling a receiver on loopback when a job ends: delivered and signed, retried through a
// receiver that fails and one that hangs, abandoned at a port that refuses, and a URL the admin
// did not allow refused at submission.
#include "service/notifier.hpp"

#include <gtest/gtest.h>
#include <httplib.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "common/error.hpp"
#include "common/sha256.hpp"
#include "daemon_fixture.hpp"

namespace hbake::service {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;

const std::string kRocks = std::string(HBAKE_EXAMPLES) + "/rocks.png";
const std::string kSecret = "a-test-key-of-32-bytes-0123456789";

// The field and message of a refusal, or ("", "") when `url` is accepted.
std::pair<std::string, std::string> refusal(const NotifyConfig& c, const std::string& url) {
  try {
    checked_notify_url(c, url);
    return {"", ""};
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::invalid_spec) << url;
    return {e.field(), e.what()};
  }
}

TEST(NotifyUrl, OnlyHostsTheAdminAllowedAndOnlyPlainHttpUrls) {
  NotifyConfig c;
  c.allow = {"127.0.0.1", "hooks.studio:8443"};
  const NotifyUrl u = checked_notify_url(c, "http://127.0.0.1:9999/hbake/done?farm=a");
  EXPECT_EQ(u.scheme, "http");
  EXPECT_EQ(u.host, "127.0.0.1");
  EXPECT_EQ(u.port, 9999);
  EXPECT_EQ(u.target, "/hbake/done?farm=a");
  const NotifyUrl h = checked_notify_url(c, "HTTPS://Hooks.Studio:8443");
  EXPECT_EQ(h.scheme, "https");
  EXPECT_EQ(h.host, "hooks.studio");
  EXPECT_EQ(h.target, "/");
  EXPECT_EQ(checked_notify_url(c, "http://127.0.0.1?x=1").target, "/?x=1");
  EXPECT_EQ(checked_notify_url(c, "http://127.0.0.1").port, 80);
  for (const char* bad : {"https://hooks.studio/hbake",           // port 443: only 8443 is allowed
                          "http://10.0.0.7/hbake",                // not allowed
                          "http://127.0.0.1.attacker.example/x",  // a longer host is another host
                          "http://attacker.example#@127.0.0.1/",  // fragment
                          "http://user:pw@127.0.0.1/",            // user info
                          "http://127.0.0.1@attacker.example/",   // user info hiding the host
                          "ftp://127.0.0.1/", "127.0.0.1/x", "http://:80/", "http://127.0.0.1:0/",
                          "http://127.0.0.1:99999/", "http://127.0.0.1:8x/", "http://127.0.0.1/a b",
                          "http://127.0.0.1/\r\nX-Injected: 1", "http://[::1/"}) {
    const auto [field, message] = refusal(c, bad);
    EXPECT_EQ(field, "notify") << bad;
    EXPECT_NE(message.find("notify: "), std::string::npos) << bad;
  }
  EXPECT_NE(refusal(c, "http://10.0.0.7/").second.find("--notify-allow"), std::string::npos);
  const NotifyConfig off;
  EXPECT_NE(refusal(off, "http://127.0.0.1/").second.find("calls no notify URLs"),
            std::string::npos);
}

// RFC 4231, test case 2; the signature is that HMAC over "timestamp.body".
TEST(NotifyUrl, SignatureIsHmacSha256OfTimestampDotBody) {
  EXPECT_EQ(hmac_sha256_hex("Jefe", "what do ya want for nothing?"),
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843");
  EXPECT_EQ(notify_signature("Jefe", 1766620800, "{}"),
            "sha256=" + hmac_sha256_hex("Jefe", "1766620800.{}"));
  EXPECT_NE(notify_signature("Jefe", 1766620801, "{}"), notify_signature("Jefe", 1766620800, "{}"));
}

// A loopback receiver: answers each call with the next of `plan` (a status, or 0: hang for 3 s,
// longer than the daemon's timeout, then 200), 200 once the plan is used up; keeps every call.
class Receiver {
 public:
  struct Call {
    std::string body, signature, timestamp, event;
  };
  explicit Receiver(std::vector<int> plan) : plan_(std::move(plan)) {
    server_.Post("/hook", [this](const httplib::Request& req, httplib::Response& res) {
      int status = 200;
      {
        std::lock_guard lock(mutex_);
        calls_.push_back({req.body, req.get_header_value("X-Hbake-Signature"),
                          req.get_header_value("X-Hbake-Timestamp"),
                          req.get_header_value("X-Hbake-Event")});
        if (next_ < plan_.size()) status = plan_[next_++];
      }
      if (status == 0) {
        std::this_thread::sleep_for(3s);
        status = 200;
      }
      res.status = status;
      res.set_content("{}", "application/json");
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    // Listening before anything may stop it: a stop() that comes first is lost (cpp-httplib).
    while (!server_.is_running()) std::this_thread::sleep_for(1ms);
  }
  ~Receiver() {
    server_.stop();
    thread_.join();
  }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/hook"; }
  std::vector<Call> calls() const {
    std::lock_guard lock(mutex_);
    return calls_;
  }
  // Waits until `n` calls arrived (false after `limit`).
  bool wait_for(std::size_t n, std::chrono::seconds limit = 60s) const {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
      if (calls().size() >= n) return true;
      std::this_thread::sleep_for(50ms);
    }
    return false;
  }

 private:
  httplib::Server server_;
  std::vector<int> plan_;
  std::size_t next_ = 0;
  mutable std::mutex mutex_;
  std::vector<Call> calls_;
  int port_ = 0;
  std::thread thread_;
};

class NotifyDaemon : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("hbake-notify-" + std::to_string(::getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ofstream(dir_ / "secret") << kSecret << "\n";
  }
  void TearDown() override {
    daemon_.reset();
    fs::remove_all(dir_);
  }
  // A daemon that may call 127.0.0.1 (one try a second at most `attempts` times).
  test::Daemon& start(std::vector<std::string> extra, int attempts = 3) {
    std::vector<std::string> args = {"--notify-allow",           "127.0.0.1",
                                     "--notify-secret-file",     (dir_ / "secret").string(),
                                     "--notify-attempts",        std::to_string(attempts),
                                     "--notify-timeout-seconds", "1"};
    args.insert(args.end(), extra.begin(), extra.end());
    daemon_ = std::make_unique<test::Daemon>(dir_ / "data", args, "", dir_ / "daemon.log");
    EXPECT_TRUE(daemon_->wait_live());
    return *daemon_;
  }
  httplib::Result submit(const std::string& notify, const json& spec = {{"outputs", {"normal"}}}) {
    httplib::MultipartFormDataItems items = {
        {"spec", spec.dump(), "", "application/json"},
        {"height", test::read_file(kRocks), "rocks.png", "image/png"}};
    if (!notify.empty()) items.push_back({"notify", notify, "", "text/plain"});
    return daemon_->client().Post("/v1/jobs", items);
  }
  json job(const std::string& id) {
    return json::parse(daemon_->client().Get("/v1/jobs/" + id)->body);
  }
  std::string log() const { return test::read_file(dir_ / "daemon.log"); }
  std::string metrics() { return daemon_->client().Get("/metrics")->body; }

  fs::path dir_;
  std::unique_ptr<test::Daemon> daemon_;
};

// The job ends and its URL hears it once: the job resource, signed with the daemon's key.
TEST_F(NotifyDaemon, AFinishedJobIsPostedSignedToItsUrl) {
  Receiver receiver({});
  start({});
  auto r = submit(receiver.url(), {{"outputs", {"normal", "ao"}}, {"quality", "draft"}});
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  const std::string id = json::parse(r->body)["id"];
  EXPECT_EQ(json::parse(r->body)["notify"], receiver.url());
  ASSERT_TRUE(receiver.wait_for(1, 120s)) << log();
  const Receiver::Call call = receiver.calls().at(0);
  const json sent = json::parse(call.body);
  EXPECT_EQ(sent["id"], id);
  EXPECT_EQ(sent["state"], "succeeded");
  EXPECT_EQ(sent["outputs"].size(), 2u);
  EXPECT_EQ(call.event, "job.ended");
  EXPECT_EQ(call.signature, "sha256=" + hmac_sha256_hex(kSecret, call.timestamp + "." + call.body));
  const auto age =
      std::chrono::system_clock::now().time_since_epoch() / 1s - std::stoll(call.timestamp);
  EXPECT_LT(std::abs(age), 300);
  // What the API shows is what was sent.
  const json now = job(id);
  EXPECT_EQ(now["state"], "succeeded");
  EXPECT_EQ(now["outputs"], sent["outputs"]);
  std::this_thread::sleep_for(1500ms);
  EXPECT_EQ(receiver.calls().size(), 1u);  // once: a 200 ends it
  EXPECT_NE(metrics().find("hbake_notifications_total{result=\"delivered\"} 1"), std::string::npos);
}

// A receiver that fails (503), then hangs past the timeout, is tried again, a second and then
// two later, and the third try delivers; the job (canceled while queued) is told too.
TEST_F(NotifyDaemon, AFailingThenHangingReceiverIsRetriedUntilItAnswers) {
  Receiver receiver({503, 0});
  start({"--devices", "none"});
  auto r = submit(receiver.url());
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "no answer");
  const std::string id = json::parse(r->body)["id"];
  const auto canceled_at = std::chrono::steady_clock::now();
  ASSERT_EQ(daemon_->client().Delete("/v1/jobs/" + id)->status, 200);
  ASSERT_TRUE(receiver.wait_for(3, 60s)) << log();
  const auto took = std::chrono::steady_clock::now() - canceled_at;
  EXPECT_GE(took, 3s);  // 1 s, then 2 s between the tries, beside the 1 s timeout
  const auto calls = receiver.calls();
  for (const auto& c : calls) {
    EXPECT_EQ(json::parse(c.body)["state"], "canceled");
    EXPECT_EQ(c.signature, "sha256=" + hmac_sha256_hex(kSecret, c.timestamp + "." + c.body));
  }
  std::this_thread::sleep_for(1500ms);
  EXPECT_EQ(receiver.calls().size(), 3u);
  const std::string m = metrics();
  EXPECT_NE(m.find("hbake_notifications_total{result=\"retried\"} 2"), std::string::npos) << m;
  EXPECT_NE(m.find("hbake_notifications_total{result=\"delivered\"} 1"), std::string::npos) << m;
  EXPECT_NE(log().find("answered 503"), std::string::npos) << log();
}

// A port where nothing listens: each try fails at once; after the last the notification is
// abandoned and logged, and the job is as it was.
TEST_F(NotifyDaemon, AnUnreachableReceiverIsAbandonedAfterItsAttempts) {
  std::string url;
  {
    Receiver gone({});
    url = gone.url();
  }  // stopped: the port refuses
  start({"--devices", "none"}, 2);
  auto r = submit(url);
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "no answer");
  const std::string id = json::parse(r->body)["id"];
  ASSERT_EQ(daemon_->client().Delete("/v1/jobs/" + id)->status, 200);
  bool abandoned = false;
  for (int i = 0; i < 200 && !abandoned; ++i) {
    abandoned = log().find("abandoned after 2 attempts") != std::string::npos;
    if (!abandoned) std::this_thread::sleep_for(50ms);
  }
  EXPECT_TRUE(abandoned) << log();
  EXPECT_EQ(job(id)["state"], "canceled");
  EXPECT_NE(metrics().find("hbake_notifications_total{result=\"abandoned\"} 1"), std::string::npos);
}

// A URL the admin did not allow, or any URL on a daemon with no --notify-allow, is refused
// with the field named, and nothing is queued.
TEST_F(NotifyDaemon, AUrlTheAdminDidNotAllowIsRefusedAtSubmission) {
  start({"--devices", "none"});
  for (const char* url : {"http://192.0.2.10/hook", "http://localhost:1/hook", "file:///etc/passwd",
                          "http://127.0.0.1:80@192.0.2.10/"}) {
    auto r = submit(url);
    ASSERT_TRUE(r) << url;
    EXPECT_EQ(r->status, 422) << url << " " << r->body;
    EXPECT_EQ(json::parse(r->body)["error"]["field"], "notify") << r->body;
  }
  EXPECT_EQ(json::parse(daemon_->client().Get("/v1/jobs")->body)["jobs"].size(), 0u);
  daemon_.reset();
  daemon_ =
      std::make_unique<test::Daemon>(dir_ / "plain", std::vector<std::string>{"--devices", "none"});
  ASSERT_TRUE(daemon_->wait_live());
  auto r = submit("http://127.0.0.1:1/hook");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 422) << r->body;
  EXPECT_NE(r->body.find("--notify-allow"), std::string::npos) << r->body;
}

}  // namespace
}  // namespace hbake::service
