// Hostile bytes in every field of a request, against the real daemon on loopback: each gets a
// 4xx with a JSON error body (or is accepted with its text made valid), never a 5xx, a crash or
// a job folder without a job.
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "daemon_fixture.hpp"
#include "raw_http.hpp"

namespace hbake {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

using test::read_file;

const std::string kRocks = std::string(HBAKE_EXAMPLES) + "/rocks.png";

using test::Answer;
using test::exchange;
using test::exchange_until_closed;

std::string multipart_request(const std::string& spec, const std::string& image,
                              const std::string& filename, const std::string& extra_headers = "",
                              const std::string& part_name = "height",
                              const std::string& path = "/v1/jobs") {
  const std::string body = "--B0undary\r\nContent-Disposition: form-data; name=\"spec\"\r\n\r\n" +
                           spec + "\r\n--B0undary\r\nContent-Disposition: form-data; name=\"" +
                           part_name + "\"; filename=\"" + filename +
                           "\"\r\nContent-Type: image/png\r\n\r\n" + image + "\r\n--B0undary--\r\n";
  return "POST " + path + " HTTP/1.1\r\nHost: x\r\n" + extra_headers +
         "Content-Type: multipart/form-data; boundary=B0undary\r\nContent-Length: " +
         std::to_string(body.size()) + "\r\n\r\n" + body;
}

class HostileInput : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("hbake-hostile-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    daemon_ = std::make_unique<test::Daemon>(dir_ / "var");
    ASSERT_TRUE(daemon_->wait_live());
  }
  void TearDown() override {
    daemon_.reset();
    fs::remove_all(dir_);
  }
  int job_folders() const {
    int n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_ / "var" / "jobs")) ++n;
    return n;
  }
  int jobs_listed() {
    auto c = daemon_->client();
    auto r = c.Get("/v1/jobs?limit=500");
    return r && r->status == 200 ? static_cast<int>(json::parse(r->body)["jobs"].size()) : -1;
  }
  fs::path dir_;
  std::unique_ptr<test::Daemon> daemon_;
};

TEST_F(HostileInput, InvalidUtf8InTheSpecIsA400WithItsReason) {
  const std::string image = read_file(kRocks);
  for (const std::string& spec : {std::string("{\"outputs\":[\"ao\"],\"quality\":\"dr\xff"
                                              "aft\"}"),
                                  std::string("{\"outputs\":[\"ao\"],\"x\xc3\x28\":1}"),
                                  std::string("{\"outputs\":[\"a\xe2\x82o\"]}")}) {
    const Answer a = exchange(daemon_->port(), multipart_request(spec, image, "rocks.png"));
    EXPECT_EQ(a.status, 400) << a.head;
    ASSERT_TRUE(json::accept(a.body)) << a.body;
    EXPECT_EQ(json::parse(a.body)["error"]["field"], "spec");
  }
  EXPECT_EQ(job_folders(), 0);
}

// A filename is metadata: the job is accepted, its filename kept with the bad bytes replaced,
// and every answer that shows it serialises.
TEST_F(HostileInput, InvalidUtf8FilenameIsAcceptedAsValidText) {
  const Answer a = exchange(daemon_->port(),
                            multipart_request("{\"outputs\":[\"ao\"],\"quality\":\"draft\"}",
                                              read_file(kRocks), std::string("rocks\xff\xfe.png")));
  ASSERT_EQ(a.status, 202) << a.head << a.body;
  const json job = json::parse(a.body);
  EXPECT_EQ(job["input"]["filename"], "rocks\xef\xbf\xbd\xef\xbf\xbd.png");  // two U+FFFD
  auto c = daemon_->client();
  auto listed = c.Get("/v1/jobs");
  ASSERT_TRUE(listed);
  EXPECT_EQ(listed->status, 200);
  EXPECT_TRUE(json::accept(listed->body));
  EXPECT_EQ(job_folders(), 1);
  EXPECT_EQ(jobs_listed(), 1);
}

// A path the API has, asked with a method it does not take there: 405 with Allow, not 404.
// A request the library stops reading part-way (a header line over its limit; a body over the
// upload limit) gets one answer and the connection closes: the bytes after it are no request
// boundary, so nothing in them is parsed and answered as a request of its own. (Before the fix
// the over-long line gave four 400s on a kept-alive connection, and a client reusing it read
// them as the answers to its next requests.)
TEST_F(HostileInput, ARequestLeftUnreadGetsOneAnswerAndTheConnectionCloses) {
  const std::string next = "GET /livez HTTP/1.1\r\nHost: x\r\n\r\n";
  const std::string long_line =
      "PUT /livez HTTP/1.1\r\nHost: x\r\nContent-Length: 2\r\nX: " + std::string(9000, 'a') +
      "\r\n\r\n{}" + next;
  const std::string big_body =
      "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: text/plain\r\n"
      "Content-Length: 100000000000\r\n\r\nGET /livez HTTP/1.1\r\n\r\n";
  for (const std::string& request : {long_line, big_body}) {
    const std::string in = exchange_until_closed(daemon_->port(), request, 10);
    std::size_t answers = 0;
    for (std::size_t at = 0; (at = in.find("HTTP/1.1 ", at)) != std::string::npos; ++at) ++answers;
    EXPECT_EQ(answers, 1u) << in.substr(0, 600);
    EXPECT_EQ(in.rfind("HTTP/1.1 4", 0), 0u) << in.substr(0, 200);
    EXPECT_NE(in.find("Connection: close"), std::string::npos) << in.substr(0, 400);
  }
}

TEST_F(HostileInput, AnotherMethodOnAKnownPathIs405WithAllow) {
  const Answer patch =
      exchange(daemon_->port(), "PATCH /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n");
  EXPECT_EQ(patch.status, 405) << patch.head;
  EXPECT_NE(patch.head.find("Allow: GET, HEAD, POST"), std::string::npos) << patch.head;
  EXPECT_EQ(json::parse(patch.body)["error"]["code"], "method_not_allowed");
  const Answer put = exchange(daemon_->port(),
                              "PUT /v1/jobs/abc HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n");
  EXPECT_EQ(put.status, 405) << put.head;
  EXPECT_NE(put.head.find("Allow: GET, HEAD, DELETE"), std::string::npos) << put.head;
  // A known method with an id the routes do not take stays 404.
  const Answer bad_id = exchange(daemon_->port(), "GET /v1/jobs/a~b HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_EQ(bad_id.status, 404) << bad_id.head;
  const Answer nowhere =
      exchange(daemon_->port(), "PATCH /nowhere HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n");
  EXPECT_EQ(nowhere.status, 404) << nowhere.head;
}

TEST_F(HostileInput, HostileBytesInEveryFieldGetA4xx) {
  const std::string image = read_file(kRocks);
  const std::string ok_spec = "{\"outputs\":[\"ao\"],\"quality\":\"draft\"}";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"path bytes", "GET /v1/jobs/\xff\xfe HTTP/1.1\r\nHost: x\r\n\r\n"},
      {"path escapes", "GET /v1/jobs/%ff%00%c3%28 HTTP/1.1\r\nHost: x\r\n\r\n"},
      {"output name", "GET /v1/jobs/abc/outputs/%ff.exr HTTP/1.1\r\nHost: x\r\n\r\n"},
      {"state", "GET /v1/jobs?state=%ff%fe HTTP/1.1\r\nHost: x\r\n\r\n"},
      {"limit", "GET /v1/jobs?limit=%ff HTTP/1.1\r\nHost: x\r\n\r\n"},
      {"limit huge", "GET /v1/jobs?limit=99999999999999999999 HTTP/1.1\r\nHost: x\r\n\r\n"},
      {"page token", "GET /v1/jobs?page_token=-1e9999 HTTP/1.1\r\nHost: x\r\n\r\n"},
      {"format", "GET /v1/jobs/abc/outputs/ao.exr?format=%ff HTTP/1.1\r\nHost: x\r\n\r\n"},
      {"idempotency key",
       multipart_request(ok_spec, "not an image", "h.png", "Idempotency-Key: \xff\x80\x01\r\n")},
      {"idempotency key long",
       multipart_request(ok_spec, image, "h.png",
                         "Idempotency-Key: " + std::string(300, 'k') + "\r\n")},
      {"filename long", multipart_request(ok_spec, image, std::string(300, 'f') + ".png")},
      {"part name", multipart_request(ok_spec, image, "h.png", "", "he\xffight")},
      {"boundary",
       "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: multipart/form-data; "
       "boundary=\xff\r\nContent-Length: 10\r\n\r\n--\xff\r\n\r\n--"},
      {"not multipart",
       "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: text/plain\r\n"
       "Content-Length: 4\r\n\r\n\xff\xfe\xfd\xfc"},
      {"content length", "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: -5\r\n\r\n"},
      {"content length junk", "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 1x\r\n\r\n"},
      {"encoding",
       "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Encoding: \xff\r\n"
       "Content-Length: 1\r\n\r\nx"},
      {"spec not object", multipart_request("[\xff]", image, "h.png")},
      {"spec deep",
       multipart_request(std::string(5000, '[') + std::string(5000, ']'), image, "h.png")},
      {"method", "\xff\xfe /v1/jobs HTTP/1.1\r\nHost: x\r\n\r\n"},
      {"scene light type",
       multipart_request("{\"scene\":{\"lights\":[{\"type\":\"\xff\"}]}}", image, "h.png")},
      {"scene numbers",
       multipart_request("{\"scene\":{\"lights\":[{\"type\":\"directional\",\"elevation\":"
                         "[1e308,-1e308],\"azimuth\":[\"a\",null]}],\"epsilon\":-0}}",
                         image, "h.png")},
      {"scene deep",
       multipart_request("{\"scene\":" + std::string(3000, '[') + std::string(3000, ']') + "}",
                         image, "h.png")},
      {"plan spec bytes", multipart_request("{\"outputs\":[\"\xff\xfe\"]}", image, "h.png", "",
                                            "height", "/v1/plans")},
      {"plan image",
       multipart_request(ok_spec, "\x89PNG\r\n\x1a\n\xff\xff", "h.png", "", "height", "/v1/plans")},
      {"plan shadow without lights",
       multipart_request("{\"outputs\":[\"shadow\"]}", image, "h.png", "", "height", "/v1/plans")},
      {"version", "GET /v1/jobs HTTP/9.\xff\r\nHost: x\r\n\r\n"},
  };
  for (const auto& [what, request] : cases) {
    const Answer a = exchange(daemon_->port(), request);
    EXPECT_GE(a.status, 400) << what << ": " << a.head;
    EXPECT_LT(a.status, 500) << what << ": " << a.head << "\n" << a.body;
    if (a.head.find("application/json") != std::string::npos) {
      EXPECT_TRUE(json::accept(a.body)) << what << ": " << a.body;
    }
    auto c = daemon_->client();
    auto live = c.Get("/livez");
    ASSERT_TRUE(live) << "the daemon died on: " << what;
  }
  // Nothing refused left a folder behind.
  EXPECT_EQ(job_folders(), jobs_listed());
}

}  // namespace
}  // namespace hbake
