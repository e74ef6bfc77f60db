// The HTTP front's and the API's strictness, against the real daemon on loopback (issue 29):
// what a lenient parse let through or answered wrongly; each test names the leniency it closes.
#include <gtest/gtest.h>
#include <httplib.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "daemon_fixture.hpp"
#include "raw_http.hpp"

namespace hbake {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
using test::Answer;
using test::exchange;
using test::read_file;

const std::string kRocks = std::string(HBAKE_EXAMPLES) + "/rocks.png";

class HttpStrictness : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("hbake-strict-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    daemon_.reset();
    fs::remove_all(dir_);
  }
  // `queue_only`: --devices none, so that jobs stay queued.
  test::Daemon& start(bool queue_only = false) {
    std::vector<std::string> args;
    if (queue_only) args = {"--devices", "none"};
    daemon_ = std::make_unique<test::Daemon>(dir_ / "var", args);
    EXPECT_TRUE(queue_only ? daemon_->wait_live() : daemon_->wait_ready());
    return *daemon_;
  }
  httplib::Result submit(const std::string& spec_text) {
    auto c = daemon_->client();
    static const std::string image = read_file(kRocks);
    httplib::MultipartFormDataItems items = {{"spec", spec_text, "", "application/json"},
                                             {"height", image, "rocks.png", "image/png"}};
    return c.Post("/v1/jobs", items);
  }
  json wait_final(const std::string& id) {
    auto c = daemon_->client();
    for (int i = 0; i < 1200; ++i) {
      auto r = c.Get(("/v1/jobs/" + id).c_str());
      if (r && r->status == 200) {
        const json j = json::parse(r->body);
        const std::string s = j["state"];
        if (s == "succeeded" || s == "failed" || s == "canceled") return j;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return {};
  }
  // A succeeded job's stored normal map: its URL and bytes.
  std::pair<std::string, std::string> baked_file() {
    auto r = submit(R"({"outputs": ["normal"], "quality": "draft"})");
    EXPECT_TRUE(r && r->status == 202) << (r ? r->body : "no answer");
    const json job = wait_final(json::parse(r->body)["id"]);
    EXPECT_EQ(job.value("state", ""), "succeeded") << job.dump();
    const std::string url = job["outputs"][0]["url"];
    auto c = daemon_->client();
    auto whole = c.Get(url.c_str());
    EXPECT_TRUE(whole && whole->status == 200);
    return {url, whole ? whole->body : ""};
  }
  Answer raw(const std::string& request, bool no_body = false) {
    return exchange(daemon_->port(), request, no_body);
  }
  static std::string error_code(const Answer& a) {
    return json::accept(a.body) ? json::parse(a.body)["error"].value("code", "") : "";
  }
  static std::string error_field(const Answer& a) {
    return json::accept(a.body) ? json::parse(a.body)["error"].value("field", "") : "";
  }
  Answer get(const std::string& target, const std::string& headers = "") {
    return raw("GET " + target + " HTTP/1.1\r\nHost: x\r\n" + headers + "\r\n");
  }

  fs::path dir_;
  std::unique_ptr<test::Daemon> daemon_;
};

// One range: 206 with exactly those bytes and Content-Range. Several (the issue's "0-9,100-"
// came back 206 labelled "bytes 0-9/0" and cut mid-part; "0-,0-" as empty parts labelled
// "0-18446744073709551615/0"): 200 with the whole file, which RFC 9110 14.2 allows.
TEST_F(HttpStrictness, OneRangeIs206AndSeveralAreTheWholeFile) {
  start();
  const auto [url, file] = baked_file();
  const std::size_t n = file.size();
  ASSERT_GT(n, 200u);
  const std::string len = std::to_string(n);
  struct Case {
    std::string range;
    std::size_t first, count;
  };
  const std::vector<Case> partial = {
      {"bytes=0-9", 0, 10},
      {"bytes=100-100", 100, 1},
      {"bytes=-10", n - 10, 10},                           // suffix
      {"bytes=" + std::to_string(n - 5) + "-", n - 5, 5},  // to the end
      {"bytes=10-99999999999999999999999", 10, n - 10},    // a last-pos past the end is clamped
      {"bytes=-99999999", 0, n},                           // a suffix longer than the file
      {"BYTES=0-0", 0, 1},                                 // the unit is case-insensitive
      {"bytes=0-9,,", 0, 10},                              // empty list elements are no range
  };
  for (const Case& c : partial) {
    const Answer a = get(url, "Range: " + c.range + "\r\n");
    EXPECT_EQ(a.status, 206) << c.range << "\n" << a.head;
    EXPECT_EQ(a.header("Content-Range"), "bytes " + std::to_string(c.first) + "-" +
                                             std::to_string(c.first + c.count - 1) + "/" + len)
        << c.range;
    EXPECT_EQ(a.body, file.substr(c.first, c.count)) << c.range;
    EXPECT_EQ(a.header("Accept-Ranges"), "bytes") << c.range;
  }
  for (const std::string range : {"bytes=0-9,100-", "bytes=0-,0-", "bytes=0-50,20-30",
                                  "bytes=50-60,0-9", "bytes=-5,0-4", "items=0-5", "garbage"}) {
    const Answer a = get(url, "Range: " + range + "\r\n");
    EXPECT_EQ(a.status, 200) << range << "\n" << a.head;
    EXPECT_FALSE(a.has_header("Content-Range")) << range << "\n" << a.head;
    EXPECT_EQ(a.header("Content-Type"), "image/x-exr") << range;
    EXPECT_EQ(a.body, file) << range;
  }
  // If-Range: the range when the ETag is the file's, the whole file otherwise.
  const std::string etag = get(url).header("ETag");
  ASSERT_FALSE(etag.empty());
  EXPECT_EQ(get(url, "Range: bytes=0-9\r\nIf-Range: " + etag + "\r\n").status, 206);
  const Answer stale = get(url, "Range: bytes=0-9\r\nIf-Range: \"another\"\r\n");
  EXPECT_EQ(stale.status, 200);
  EXPECT_EQ(stale.body, file);
  // HEAD ignores Range (defined for GET only): the whole length.
  const Answer head = raw("HEAD " + url + " HTTP/1.1\r\nHost: x\r\nRange: bytes=0-9\r\n\r\n", true);
  EXPECT_EQ(head.status, 200) << head.head;
  EXPECT_EQ(head.header("Content-Length"), len) << head.head;
  // The manifest is a file like the maps.
  const std::string manifest = url.substr(0, url.rfind('/')) + "/manifest.json";
  const Answer m = get(manifest, "Range: bytes=0-0\r\n");
  EXPECT_EQ(m.status, 206) << m.head;
  EXPECT_EQ(m.body, "{");
}

TEST_F(HttpStrictness, UnsatisfiableAndInvalidRangesAre416WithTheLength) {
  start();
  const auto [url, file] = baked_file();
  const std::string len = std::to_string(file.size());
  for (const std::string& range : std::vector<std::string>{
           "bytes=" + len + "-",                 // starts at the end
           "bytes=" + len + "-" + len + "0",     // starts past it
           "bytes=99999999999999999999999999-",  // far past it (no overflow)
           std::string("bytes=-0"),              // a suffix of no byte
           std::string("bytes=5-2"),             // reversed
           std::string("bytes=abc"),             // malformed
           std::string("bytes="),                // empty set
           std::string("bytes=,"),               // no range in the list
           std::string("bytes=1-2-3"),           //
           std::string("bytes=0 - 5"),           // no whitespace inside a range
           std::string("bytes=0-5x"),            //
           std::string("bytes=0-1,x"),           // one bad range spoils the set
           std::string("bytes=+1-2"),            //
       }) {
    const Answer a = get(url, "Range: " + range + "\r\n");
    EXPECT_EQ(a.status, 416) << range << "\n" << a.head;
    EXPECT_EQ(a.header("Content-Range"), "bytes */" + len) << range << "\n" << a.head;
    EXPECT_EQ(error_code(a), "range_not_satisfiable") << range << " " << a.body;
    // Not an answer for a cache to keep in place of the file.
    EXPECT_FALSE(a.has_header("Cache-Control")) << range << "\n" << a.head;
  }
  // The daemon's 416 is the only one: the library no longer answers a range before the route.
  const Answer reversed = get(url, "Range: bytes=9-0\r\n");
  EXPECT_EQ(reversed.header("Content-Type"), "application/json");
}

// TRACE, CONNECT and methods the API has nowhere were 400 "could not be read": 405 with the
// path's methods (404 for a path the API does not have, as for every method).
TEST_F(HttpStrictness, UnknownMethodsAre405WithAllow) {
  start(true);
  struct Case {
    std::string method, path, allow;
  };
  for (const Case& c : std::vector<Case>{{"TRACE", "/v1/jobs", "GET, HEAD, POST"},
                                         {"TRACE", "/", "GET, HEAD"},
                                         {"CONNECT", "/livez", "GET, HEAD"},
                                         {"FOO", "/v1/jobs/abc", "GET, HEAD, DELETE"},
                                         {"PROPFIND", "/v1/jobs?state=queued", "GET, HEAD, POST"},
                                         {"get", "/livez", "GET, HEAD"}}) {
    const Answer a = raw(c.method + " " + c.path + " HTTP/1.1\r\nHost: x\r\n\r\n");
    EXPECT_EQ(a.status, 405) << c.method << " " << c.path << "\n" << a.head;
    EXPECT_EQ(a.header("Allow"), c.allow) << c.method << " " << c.path;
    EXPECT_EQ(error_code(a), "method_not_allowed") << a.body;
  }
  EXPECT_EQ(raw("TRACE /nowhere HTTP/1.1\r\nHost: x\r\n\r\n").status, 404);
  // Not a token at all: the request line is malformed.
  EXPECT_EQ(raw("G(T /livez HTTP/1.1\r\nHost: x\r\n\r\n").status, 400);
}

// Heads RFC 9112 tells a server to refuse, each answered 400 (a JSON error, the connection
// closed) before any handler runs; the lenient parse let "Content-Length : 5" through as
// another field, NUL and control bytes into values, and skipped a bare-LF line unseen.
TEST_F(HttpStrictness, MalformedHeadsAre400BeforeAnyHandler) {
  start(true);
  const std::string ok = "Host: x\r\n";
  const std::string nul(1, '\0');
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"space before the colon", "GET /livez HTTP/1.1\r\nHost: x\r\nContent-Length : 0\r\n\r\n"},
      {"tab before the colon", "GET /livez HTTP/1.1\r\nHost: x\r\nX-Note\t: 1\r\n\r\n"},
      {"space before the colon, with a body",
       "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length : 5\r\n\r\nabcde"},
      {"NUL in a value", "GET /livez HTTP/1.1\r\nHost: x\r\nX-Note: a" + nul + "b\r\n\r\n"},
      {"SOH in a value",
       "GET /livez HTTP/1.1\r\nHost: x\r\nX-Note: a\x01"
       "b\r\n\r\n"},
      {"DEL in a value", "GET /livez HTTP/1.1\r\nHost: x\r\nX-Note: a\x7f\r\n\r\n"},
      {"control byte in a name", "GET /livez HTTP/1.1\r\nHost: x\r\nX\x01Y: 1\r\n\r\n"},
      {"NUL in a name", "GET /livez HTTP/1.1\r\nHost: x\r\nX" + nul + "Y: 1\r\n\r\n"},
      {"obsolete line folding", "GET /livez HTTP/1.1\r\nHost: x\r\nX-Note: a\r\n b\r\n\r\n"},
      {"bare LF", "GET /livez HTTP/1.1\r\nHost: x\r\nX-Note: a\nContent-Length: 5\r\n\r\n"},
      {"bare CR", "GET /livez HTTP/1.1\r\nHost: x\r\nX-Note: a\rb\r\n\r\n"},
      {"no colon", "GET /livez HTTP/1.1\r\nHost: x\r\nJust words\r\n\r\n"},
      {"empty name", "GET /livez HTTP/1.1\r\nHost: x\r\n: 1\r\n\r\n"},
      {"two Content-Lengths",
       "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\nContent-Length: 0\r\n\r\n"},
      {"Content-Length not a number",
       "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: +5\r\n\r\nabcde"},
      {"Content-Length and Transfer-Encoding",
       "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\n"
       "Transfer-Encoding: chunked\r\n\r\n0\r\n\r\n"},
      {"two Hosts", "GET /livez HTTP/1.1\r\nHost: x\r\nHost: y\r\n\r\n"},
      {"two Authorizations",
       "GET /livez HTTP/1.1\r\nHost: x\r\nAuthorization: a\r\nAuthorization: b\r\n\r\n"},
      {"two spaces in the request line", "GET  /livez HTTP/1.1\r\nHost: x\r\n\r\n"},
      {"control byte in the target", "GET /li\x01vez HTTP/1.1\r\nHost: x\r\n\r\n"},
  };
  for (const auto& [what, request] : cases) {
    const std::string in = test::exchange_until_closed(daemon_->port(), request, 10);
    EXPECT_EQ(in.rfind("HTTP/1.1 400 ", 0), 0u) << what << "\n" << in.substr(0, 300);
    const auto body_at = in.find("\r\n\r\n");
    ASSERT_NE(body_at, std::string::npos) << what;
    const std::string body = in.substr(body_at + 4);
    ASSERT_TRUE(json::accept(body)) << what << ": " << body;
    EXPECT_EQ(json::parse(body)["error"]["code"], "malformed_request") << what;
    EXPECT_NE(in.find("Connection: close"), std::string::npos) << what;
    EXPECT_EQ(in.find("HTTP/1.1 ", 1), std::string::npos) << what << ": a second answer";
  }
  // The message names what was wrong.
  const Answer colon = raw("GET /livez HTTP/1.1\r\nHost: x\r\nContent-Length : 0\r\n\r\n");
  EXPECT_NE(colon.body.find("Content-Length"), std::string::npos) << colon.body;
  // What the RFC allows stays allowed: a tab or obs-text in a value, OWS around it.
  for (const std::string& fine :
       {std::string("X-Note: a\tb\r\n"), std::string("X-Note: caf\xc3\xa9 \xff\r\n"),
        std::string("X-Note:no-space\r\n"), std::string("X-Note: \t trimmed \t\r\n")}) {
    const Answer a = raw("GET /livez HTTP/1.1\r\n" + ok + fine + "\r\n");
    EXPECT_EQ(a.status, 200) << fine << "\n" << a.head;
  }
}

// ?purge=yes canceled the job instead of purging it; ?format=garbage on the manifest and an
// empty page_token were ignored or refused the other way round.
TEST_F(HttpStrictness, QueryFlagsAndEnumsAreValidated) {
  start(true);
  auto c = daemon_->client();
  auto r = submit(R"({"outputs": ["ao"], "quality": "draft"})");
  ASSERT_TRUE(r && r->status == 202) << (r ? r->body : "");
  const std::string id = json::parse(r->body)["id"];
  const std::string job = "/v1/jobs/" + id;
  for (const std::string value :
       {"1.5", "yes", "", "1", "0", "TRUE", "True", "false&purge=true", "true&purge=false"}) {
    const Answer a = raw("DELETE " + job + "?purge=" + value + " HTTP/1.1\r\nHost: x\r\n\r\n");
    EXPECT_EQ(a.status, 422) << "purge=" << value << " " << a.body;
    EXPECT_EQ(error_field(a), "purge") << a.body;
  }
  auto still = c.Get(job.c_str());
  ASSERT_TRUE(still);
  EXPECT_EQ(json::parse(still->body)["state"], "queued") << "a refused purge touched the job";
  for (const std::string file : {"manifest.json", "preview.png"})
    for (const std::string value : {"garbage", "", "exr", "png16"}) {
      const Answer a = get(job + "/outputs/" + file + "?format=" + value);
      EXPECT_EQ(a.status, 422) << file << "?format=" << value << " " << a.body;
      EXPECT_EQ(error_field(a), "format") << a.body;
    }
  const Answer map_format = get(job + "/outputs/ao.exr?format=garbage");
  EXPECT_EQ(map_format.status, 422);
  EXPECT_EQ(error_field(map_format), "format");
  // An empty page_token is the first page (the schema allows it); anything but a token is not.
  const Answer first = get("/v1/jobs?page_token=");
  EXPECT_EQ(first.status, 200) << first.body;
  EXPECT_EQ(json::parse(first.body)["jobs"].size(), 1u);
  EXPECT_EQ(get("/v1/jobs?page_token=abc").status, 422);
  EXPECT_EQ(error_field(get("/v1/jobs?limit=")), "limit");
  EXPECT_EQ(error_field(get("/v1/jobs?state=queued&state=running")), "state");
  // purge=false cancels; purge=true purges.
  const Answer canceled = raw("DELETE " + job + "?purge=false HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_EQ(canceled.status, 200) << canceled.body;
  EXPECT_EQ(json::parse(canceled.body)["state"], "canceled");
  EXPECT_EQ(raw("DELETE " + job + "?purge=true HTTP/1.1\r\nHost: x\r\n\r\n").status, 204);
}

// A client that accepts gzip or br gets nothing compressed: the library compressed JSON and
// text answers, and a compressed answer holding a secret beside a value the caller controls
// leaks it through its length (BREACH).
TEST_F(HttpStrictness, ResponsesAreNeverCompressed) {
  start(true);
  auto r = submit(R"({"outputs": ["ao"], "quality": "draft"})");
  ASSERT_TRUE(r && r->status == 202);
  const std::string id = json::parse(r->body)["id"];
  const std::string accept = "Accept-Encoding: gzip, deflate, br\r\n";
  for (const std::string& target :
       std::vector<std::string>{"/v1/jobs", "/v1/jobs/" + id, "/v1/devices", "/metrics",
                                "/v1/openapi.json", "/", "/nowhere"}) {
    const Answer a = get(target, accept);
    EXPECT_LT(a.status, 500) << target;
    EXPECT_FALSE(a.has_header("Content-Encoding")) << target << "\n" << a.head;
    if (a.header("Content-Type") == "application/json") {
      EXPECT_TRUE(json::accept(a.body)) << target;
    }
  }
}

// docs/api.md said a submission without a `spec` part is a 400; the daemon takes it as `{}` (all
// defaults), the OpenAPI document marks only `height` required, and curl users rely on it: the
// doc now says so.
TEST_F(HttpStrictness, ASubmissionWithoutASpecPartTakesTheDefaults) {
  start(true);
  auto c = daemon_->client();
  const std::string image = read_file(kRocks);
  auto bare = c.Post("/v1/jobs",
                     httplib::MultipartFormDataItems{{"height", image, "rocks.png", "image/png"}});
  ASSERT_TRUE(bare);
  ASSERT_EQ(bare->status, 202) << bare->body;
  auto empty = submit("{}");
  ASSERT_TRUE(empty && empty->status == 202);
  EXPECT_EQ(json::parse(bare->body)["spec"], json::parse(empty->body)["spec"]);
  // Without the height it is still refused.
  auto no_height =
      c.Post("/v1/jobs", httplib::MultipartFormDataItems{{"spec", "{}", "", "application/json"}});
  ASSERT_TRUE(no_height);
  EXPECT_EQ(no_height->status, 400) << no_height->body;
}

}  // namespace
}  // namespace hbake
