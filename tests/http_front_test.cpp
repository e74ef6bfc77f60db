// The HTTP front (server/service/http_front.hpp) in process, on loopback, with a few plain
// routes: who holds a thread, deadlines, keep-alive, pipelining, Connection: close, TLS.
#include "service/http_front.hpp"

#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <openssl/ssl.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "common/error.hpp"
#include "service/front_tls.hpp"

namespace hbake::service {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

// A front with its own serving thread.
class Front {
 public:
  explicit Front(FrontLimits limits, int handlers = 2, const TlsFiles& tls = {})
      : front_(limits, handlers, tls) {
    ::signal(SIGPIPE, SIG_IGN);
    front_.Get("/hello", [](const httplib::Request&, httplib::Response& res) {
      res.set_content("hello", "text/plain");
    });
    front_.Post("/echo", [](const httplib::Request& req, httplib::Response& res) {
      res.set_content(std::to_string(req.body.size()), "text/plain");
    });
    // A chunked response, as an event stream sends: three pieces, then the end.
    front_.Get("/chunks", [](const httplib::Request&, httplib::Response& res) {
      res.set_chunked_content_provider("text/event-stream",
                                       [n = 0](std::size_t, httplib::DataSink& sink) mutable {
                                         if (n == 3) {
                                           sink.done();
                                           return true;
                                         }
                                         const std::string piece = "piece" + std::to_string(n++);
                                         return sink.write(piece.data(), piece.size());
                                       });
    });
    // What a route sees of the fields the front takes out of the head (front_head.hpp).
    front_.Get("/fields", [](const httplib::Request& req, httplib::Response& res) {
      res.set_content(std::string(req.has_header("Range") ? "Range " : "") +
                          (req.has_header("Accept-Encoding") ? "Accept-Encoding " : "") +
                          "request_range=" + HttpFront::request_range().value_or("none"),
                      "text/plain");
    });
    front_.Get("/sleep", [](const httplib::Request&, httplib::Response& res) {
      std::this_thread::sleep_for(300ms);
      res.set_content("slept", "text/plain");
    });
    // A refusal before the body is read: the connection must close, or the unread body would be
    // parsed as the next request.
    front_.set_pre_routing_handler([](const httplib::Request& req, httplib::Response& res) {
      if (req.path == "/refuse") {
        res.status = 413;
        res.set_content("refused", "text/plain");
        res.set_header("Connection", "close");
        return httplib::Server::HandlerResponse::Handled;
      }
      return httplib::Server::HandlerResponse::Unhandled;
    });
    port_ = front_.bind("127.0.0.1", 0);
    thread_ = std::thread([this] { front_.serve(); });
  }
  ~Front() {
    front_.shutdown();
    thread_.join();
  }
  int port() const { return port_; }
  HttpFront& front() { return front_; }

 private:
  HttpFront front_;
  int port_ = 0;
  std::thread thread_;
};

int connect_to(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

void send_all(int fd, const std::string& s) {
  std::size_t done = 0;
  while (done < s.size()) {
    const ssize_t n = ::send(fd, s.data() + done, s.size() - done, MSG_NOSIGNAL);
    if (n <= 0) return;
    done += static_cast<std::size_t>(n);
  }
}

// Everything the peer sends until it closes or `timeout` passes.
std::string read_until_closed(int fd, std::chrono::milliseconds timeout, bool* closed = nullptr) {
  timeval tv{};
  tv.tv_usec = 50'000;
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  std::string out;
  const auto end = Clock::now() + timeout;
  char buf[4096];
  if (closed) *closed = false;
  while (Clock::now() < end) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n > 0) {
      out.append(buf, static_cast<std::size_t>(n));
    } else if (n == 0) {
      if (closed) *closed = true;
      break;
    } else if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
      if (closed) *closed = true;  // reset
      break;
    }
  }
  return out;
}

int count_of(const std::string& hay, const std::string& needle) {
  int n = 0;
  for (auto p = hay.find(needle); p != std::string::npos; p = hay.find(needle, p + 1)) ++n;
  return n;
}

FrontLimits quick_limits() {
  FrontLimits l;
  l.header_timeout = 1s;
  l.idle_timeout = 1s;
  l.body_grace = 1s;
  l.write_timeout = 5s;
  return l;
}

// The measure: 200 connections trickling header bytes; a fresh client's request still
// answers within 1 s (p99 over 20 probes), with only two handler threads.
TEST(HttpFront, TricklingHeadersDoNotStarveAFreshClient) {
  FrontLimits l;
  l.header_timeout = 30s;  // the trickle lasts the whole test: no deadline relief
  Front f(l, 2);
  std::vector<int> slow;
  for (int i = 0; i < 200; ++i) {
    const int fd = connect_to(f.port());
    ASSERT_GE(fd, 0);
    send_all(fd, "GET /hello HTTP/1.1\r\nHost: x\r\n");
    slow.push_back(fd);
  }
  std::vector<double> seconds;
  for (int probe = 0; probe < 20; ++probe) {
    for (int fd : slow) send_all(fd, "X-Trickle: 1\r\n");
    httplib::Client c("127.0.0.1", f.port());
    c.set_read_timeout(5);
    const auto t0 = Clock::now();
    auto r = c.Get("/hello");
    seconds.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
    ASSERT_TRUE(r) << "probe " << probe;
    EXPECT_EQ(r->body, "hello");
  }
  std::sort(seconds.begin(), seconds.end());
  EXPECT_LT(seconds.back(), 1.0) << "slowest of 20 probes";
  EXPECT_EQ(f.front().stats().reading_headers, 200);
  for (int fd : slow) ::close(fd);
}

TEST(HttpFront, HeadersMustArriveWithinTheDeadline) {
  Front f(quick_limits());
  const int fd = connect_to(f.port());
  ASSERT_GE(fd, 0);
  send_all(fd, "GET /hello HTTP/1.1\r\n");
  const auto t0 = Clock::now();
  bool closed = false;
  const std::string answer = read_until_closed(fd, 5s, &closed);
  const double waited = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_TRUE(closed);
  EXPECT_EQ(answer.rfind("HTTP/1.1 408", 0), 0u) << answer;
  EXPECT_LT(waited, 3.0);
  EXPECT_GE(f.front().stats().timed_out, 1);
  ::close(fd);
}

// Bare-LF line endings never complete a request for cpp-httplib: they time out in the front,
// never on a handler thread.
TEST(HttpFront, BareLineFeedRequestTimesOutWithoutAHandler) {
  Front f(quick_limits(), 1);
  const int fd = connect_to(f.port());
  send_all(fd, "GET /hello HTTP/1.1\nHost: x\n\n");
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(f.front().stats().in_handler, 0);
  httplib::Client c("127.0.0.1", f.port());
  auto r = c.Get("/hello");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->body, "hello");
  bool closed = false;
  read_until_closed(fd, 4s, &closed);
  EXPECT_TRUE(closed);
  ::close(fd);
}

TEST(HttpFront, IdleKeepAliveConnectionsAreClosed) {
  Front f(quick_limits());
  const int fd = connect_to(f.port());
  send_all(fd, "GET /hello HTTP/1.1\r\nHost: x\r\n\r\n");
  bool closed = false;
  const auto t0 = Clock::now();
  const std::string answer = read_until_closed(fd, 5s, &closed);
  EXPECT_EQ(count_of(answer, "HTTP/1.1 200"), 1) << answer;
  EXPECT_TRUE(closed);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 3.0);
  EXPECT_EQ(f.front().stats().open, 0);
  ::close(fd);
}

TEST(HttpFront, PipelinedRequestsAnswerInOrder) {
  Front f(quick_limits());
  const int fd = connect_to(f.port());
  send_all(fd,
           "GET /hello HTTP/1.1\r\nHost: x\r\n\r\n"
           "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\n\r\nabcde"
           "GET /nothing HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  const std::string answer = read_until_closed(fd, 5s);
  const auto a = answer.find("HTTP/1.1 200"), b = answer.find("\r\n\r\n5"),
             c = answer.find("HTTP/1.1 404");
  ASSERT_NE(a, std::string::npos) << answer;
  ASSERT_NE(b, std::string::npos) << answer;
  ASSERT_NE(c, std::string::npos) << answer;
  EXPECT_LT(a, b);
  EXPECT_LT(b, c);
  ::close(fd);
}

// A large Content-Length with a short body: cut off at the minimum rate, and the only handler
// thread is free again for everyone else meanwhile it is not.
TEST(HttpFront, StalledBodyIsCutOffAtTheMinimumRate) {
  Front f(quick_limits(), 1);
  const int fd = connect_to(f.port());
  send_all(fd, "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 1000000\r\n\r\n0123456789");
  const auto t0 = Clock::now();
  bool closed = false;
  read_until_closed(fd, 6s, &closed);
  EXPECT_TRUE(closed);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 4.0);
  httplib::Client c("127.0.0.1", f.port());
  auto r = c.Get("/hello");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->body, "hello");
  ::close(fd);
}

// Slow bodies cost a socket, not a thread (issue 29): 300 connections each sending a head with
// Content-Length 4096 and a few bytes of it are received by the gate; with two handler threads,
// a fresh client's GET and a whole POST still answer at once, and no handler thread is held.
TEST(HttpFront, SlowBodiesHoldNoHandlerThread) {
  FrontLimits l = quick_limits();
  l.body_grace = 30s;  // the bodies stay open for the whole test
  l.header_timeout = 30s;
  Front f(l, 2);
  std::vector<int> slow;
  for (int i = 0; i < 300; ++i) {
    const int fd = connect_to(f.port());
    ASSERT_GE(fd, 0);
    send_all(fd, "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 4096\r\n\r\n0123456789");
    slow.push_back(fd);
  }
  for (int i = 0; i < 200 && f.front().stats().open < 300; ++i) std::this_thread::sleep_for(10ms);
  std::vector<double> seconds;
  for (int probe = 0; probe < 20; ++probe) {
    httplib::Client c("127.0.0.1", f.port());
    c.set_read_timeout(3);  // a held handler thread would keep it waiting the whole grace
    const auto t0 = Clock::now();
    auto r = c.Get("/hello");
    auto posted = c.Post("/echo", std::string(2000, 'x'), "application/octet-stream");
    seconds.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
    ASSERT_TRUE(r && posted) << "probe " << probe;
    EXPECT_EQ(r->body, "hello");
    EXPECT_EQ(posted->body, "2000");
  }
  std::sort(seconds.begin(), seconds.end());
  std::printf("GET + POST beside 300 slow bodies: slowest of 20 %.3f s\n", seconds.back());
  EXPECT_LT(seconds.back(), 1.0);
  // The probes' own connections leave their handlers within moments; no slow body holds one.
  for (int i = 0; i < 200 && f.front().stats().in_handler > 0; ++i)
    std::this_thread::sleep_for(10ms);
  EXPECT_EQ(f.front().stats().in_handler, 0);
  for (int fd : slow) ::close(fd);
}

// `Expect: 100-continue`: the gate answers 100 before it receives the body, once; the library
// does not answer it a second time.
TEST(HttpFront, ExpectContinueIsAnsweredOnce) {
  Front f(quick_limits());
  const int fd = connect_to(f.port());
  send_all(fd,
           "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nExpect: 100-continue\r\n"
           "Connection: close\r\n\r\n");
  timeval tv{3, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  std::string interim;  // up to its blank line, however the bytes arrive
  while (interim.find("\r\n\r\n") == std::string::npos) {
    char ch = 0;
    if (::recv(fd, &ch, 1, 0) != 1) break;
    interim += ch;
  }
  EXPECT_EQ(interim, "HTTP/1.1 100 Continue\r\n\r\n");
  send_all(fd, "abcde");
  bool closed = false;
  const std::string answer = read_until_closed(fd, 3s, &closed);
  EXPECT_EQ(count_of(answer, "HTTP/1.1 "), 1) << answer;
  EXPECT_EQ(answer.rfind("HTTP/1.1 200", 0), 0u) << answer;
  EXPECT_EQ(answer.substr(answer.size() - 1), "5") << answer;
  ::close(fd);
}

// The bodies the gate receives at once are bounded: one more is answered 503 with Retry-After,
// unread, and once the first is through the next is taken.
TEST(HttpFront, BodiesOverTheBudgetAre503) {
  FrontLimits l = quick_limits();
  l.body_grace = 10s;
  l.body_budget_bytes = 8192;
  Front f(l);
  const int held = connect_to(f.port());
  send_all(held,
           "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 6000\r\nConnection: close\r\n\r\n"
           "abc");
  for (int i = 0; i < 200 && f.front().stats().open < 1; ++i) std::this_thread::sleep_for(10ms);
  std::this_thread::sleep_for(100ms);
  const int extra = connect_to(f.port());
  send_all(extra, "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 6000\r\n\r\nabc");
  bool closed = false;
  const std::string answer = read_until_closed(extra, 3s, &closed);
  EXPECT_EQ(answer.rfind("HTTP/1.1 503", 0), 0u) << answer;
  EXPECT_NE(answer.find("Retry-After: 2"), std::string::npos) << answer;
  EXPECT_NE(answer.find("\"busy\""), std::string::npos) << answer;
  EXPECT_TRUE(closed);
  send_all(held, std::string(5997, 'x'));
  const std::string echoed = read_until_closed(held, 5s);
  EXPECT_EQ(echoed.rfind("HTTP/1.1 200", 0), 0u) << echoed;
  EXPECT_EQ(echoed.substr(echoed.size() - 4), "6000") << echoed;
  httplib::Client c("127.0.0.1", f.port());
  auto posted = c.Post("/echo", std::string(6000, 'y'), "application/octet-stream");
  ASSERT_TRUE(posted);
  EXPECT_EQ(posted->body, "6000");
  ::close(held);
  ::close(extra);
}

TEST(HttpFront, RefusedBodyClosesTheConnection) {
  Front f(quick_limits());
  const int fd = connect_to(f.port());
  // The body looks like a request: were it parsed, a second answer (/hello's) would come.
  const std::string body = "GET /hello HTTP/1.1\r\nHost: x\r\n\r\n";
  send_all(fd, "POST /refuse HTTP/1.1\r\nHost: x\r\nContent-Length: " +
                   std::to_string(body.size()) + "\r\n\r\n" + body);
  bool closed = false;
  const std::string answer = read_until_closed(fd, 3s, &closed);
  EXPECT_EQ(count_of(answer, "HTTP/1.1 "), 1) << answer;
  EXPECT_NE(answer.find("413"), std::string::npos);
  EXPECT_TRUE(closed);
  ::close(fd);
}

TEST(HttpFront, ConnectionsOverTheLimitAreRefusedAtOnce) {
  FrontLimits l = quick_limits();
  l.header_timeout = 10s;
  l.max_connections = 4;
  Front f(l);
  std::vector<int> held;
  for (int i = 0; i < 4; ++i) held.push_back(connect_to(f.port()));
  for (int i = 0; i < 100 && f.front().stats().open < 4; ++i) std::this_thread::sleep_for(10ms);
  const int extra = connect_to(f.port());
  bool closed = false;
  const std::string answer = read_until_closed(extra, 3s, &closed);
  EXPECT_EQ(answer.rfind("HTTP/1.1 503", 0), 0u) << answer;
  EXPECT_TRUE(closed);
  for (int fd : held) ::close(fd);
  ::close(extra);
  for (int i = 0; i < 100 && f.front().stats().open > 0; ++i) std::this_thread::sleep_for(10ms);
  httplib::Client c("127.0.0.1", f.port());
  auto r = c.Get("/hello");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

// Requests on one keep-alive connection reuse it; handlers run in parallel across connections.
TEST(HttpFront, KeepAliveReusesTheConnectionAndHandlersRunInParallel) {
  Front f(quick_limits(), 4);
  {
    httplib::Client c("127.0.0.1", f.port());
    c.set_keep_alive(true);
    for (int i = 0; i < 20; ++i) {
      auto r = c.Get("/hello");
      ASSERT_TRUE(r);
      EXPECT_EQ(r->body, "hello");
    }
    EXPECT_EQ(f.front().stats().open, 1);
  }
  const auto t0 = Clock::now();
  std::vector<std::thread> clients;
  for (int i = 0; i < 4; ++i)
    clients.emplace_back([&] {
      httplib::Client c("127.0.0.1", f.port());
      auto r = c.Get("/sleep");
      EXPECT_TRUE(r && r->body == "slept");
    });
  for (auto& t : clients) t.join();
  // Four 300 ms handlers on four threads: well under the 1.2 s they would take in series.
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 1.1);
}

// cpp-httplib ends a chunked response when its listening socket looks closed: the front must
// look open while it serves.
TEST(HttpFront, ChunkedResponsesStreamEveryPiece) {
  Front f(quick_limits());
  httplib::Client c("127.0.0.1", f.port());
  auto r = c.Get("/chunks");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->body, "piece0piece1piece2");
}

TEST(HttpFront, HandleBytesRunsTheRouterInProcess) {
  HttpFront front(quick_limits(), 1);
  front.Get("/hello", [](const httplib::Request&, httplib::Response& res) {
    res.set_content("hello", "text/plain");
  });
  const std::string two = front.handle_bytes(
      "GET /hello HTTP/1.1\r\nHost: x\r\n\r\nGET /hello HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_EQ(count_of(two, "HTTP/1.1 200"), 2) << two;
  const std::string junk = front.handle_bytes(std::string("\xff\xfe garbage\r\n\r\n", 14));
  EXPECT_NE(junk.find("HTTP/1.1 400"), std::string::npos) << junk;
}

// The head is checked before the library parses it, on the socket path and in handle_bytes
// alike: a malformed one is one 400 and the end of the connection.
TEST(HttpFront, AMalformedHeadIsOne400AndTheConnectionCloses) {
  HttpFront front(quick_limits(), 1);
  front.Get("/hello", [](const httplib::Request&, httplib::Response& res) {
    res.set_content("hello", "text/plain");
  });
  const std::string bad = "GET /hello HTTP/1.1\r\nHost : x\r\n\r\nGET /hello HTTP/1.1\r\n\r\n";
  const std::string in_process = front.handle_bytes(bad);
  EXPECT_EQ(in_process.rfind("HTTP/1.1 400 Bad Request\r\n", 0), 0u) << in_process;
  EXPECT_EQ(count_of(in_process, "HTTP/1.1 "), 1) << in_process;

  Front f(quick_limits());
  const int fd = connect_to(f.port());
  send_all(fd, bad);
  bool closed = false;
  const std::string answer = read_until_closed(fd, 3s, &closed);
  ::close(fd);
  EXPECT_TRUE(closed);
  EXPECT_EQ(answer.rfind("HTTP/1.1 400 Bad Request\r\n", 0), 0u) << answer;
  EXPECT_EQ(count_of(answer, "HTTP/1.1 "), 1) << answer;
  EXPECT_NE(answer.find("malformed_request"), std::string::npos) << answer;
  EXPECT_NE(answer.find("Connection: close"), std::string::npos) << answer;
}

// Range and Accept-Encoding never reach the library (so it neither answers a range nor
// compresses); a route reads the Range through HttpFront::request_range. The head shrinks in
// the connection's buffer: a pipelined request behind it is still found and answered.
TEST(HttpFront, RangeAndAcceptEncodingAreTakenOutOfTheHead) {
  Front f(quick_limits());
  const int fd = connect_to(f.port());
  send_all(fd,
           "GET /fields HTTP/1.1\r\nHost: x\r\nAccept-Encoding: gzip, deflate, br\r\n"
           "Range: bytes=0-1\r\n\r\nGET /hello HTTP/1.1\r\nHost: x\r\n\r\n"
           "GET /fields HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  const std::string answers = read_until_closed(fd, 3s);
  ::close(fd);
  EXPECT_EQ(count_of(answers, "HTTP/1.1 200"), 3) << answers;
  EXPECT_NE(answers.find("\r\n\r\nrequest_range=bytes=0-1"), std::string::npos) << answers;
  EXPECT_NE(answers.find("\r\n\r\nhello"), std::string::npos) << answers;
  EXPECT_NE(answers.find("\r\n\r\nrequest_range=none"), std::string::npos) << answers;
  EXPECT_EQ(answers.find("Content-Encoding"), std::string::npos) << answers;
  EXPECT_EQ(answers.find("Content-Range"), std::string::npos) << answers;
}

TEST(HttpFront, LoopbackHosts) {
  EXPECT_TRUE(is_loopback_host("127.0.0.1"));
  EXPECT_TRUE(is_loopback_host("127.8.0.1"));
  EXPECT_TRUE(is_loopback_host("::1"));
  EXPECT_TRUE(is_loopback_host("[::1]"));
  EXPECT_TRUE(is_loopback_host("localhost"));
  EXPECT_FALSE(is_loopback_host("0.0.0.0"));
  EXPECT_FALSE(is_loopback_host("::"));
  EXPECT_FALSE(is_loopback_host(""));
  EXPECT_FALSE(is_loopback_host("10.1.2.3"));
}

// ---- TLS, with a self-signed certificate made for the test.
class HttpFrontTls : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("hbake-tls-" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    cert_ = (dir_ / "cert.pem").string();
    key_ = (dir_ / "key.pem").string();
    const std::string cmd =
        "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2 "
        "-subj /CN=localhost -addext subjectAltName=IP:127.0.0.1,DNS:localhost -keyout " +
        key_ + " -out " + cert_ + " >/dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << "openssl could not make a test certificate";
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path dir_;
  std::string cert_, key_;
};

TEST_F(HttpFrontTls, ServesHttpsAndVerifiesAgainstTheCertificate) {
  Front f(quick_limits(), 2, {cert_, key_});
  EXPECT_TRUE(f.front().tls());
  httplib::SSLClient c("127.0.0.1", f.port());
  c.set_ca_cert_path(cert_.c_str());
  c.enable_server_certificate_verification(true);
  c.set_keep_alive(true);
  for (int i = 0; i < 3; ++i) {
    auto r = c.Get("/hello");
    ASSERT_TRUE(r) << httplib::to_string(r.error());
    EXPECT_EQ(r->body, "hello");
  }
  auto posted = c.Post("/echo", std::string(300'000, 'x'), "application/octet-stream");
  ASSERT_TRUE(posted);
  EXPECT_EQ(posted->body, "300000");
  // Plain HTTP on the TLS port gets no HTTP answer.
  const int fd = connect_to(f.port());
  send_all(fd, "GET /hello HTTP/1.1\r\nHost: x\r\n\r\n");
  bool closed = false;
  const std::string answer = read_until_closed(fd, 3s, &closed);
  EXPECT_EQ(answer.find("hello"), std::string::npos);
  EXPECT_TRUE(closed);
  ::close(fd);
}

// A TLS 1.2 handshake offering `ciphers` (OpenSSL names): the suite agreed, or "" when refused.
std::string tls12_suite(int port, const char* ciphers) {
  SSL_CTX* ctx = SSL_CTX_new(TLS_client_method());
  SSL_CTX_set_max_proto_version(ctx, TLS1_2_VERSION);
  EXPECT_EQ(SSL_CTX_set_cipher_list(ctx, ciphers), 1) << ciphers;
  SSL* ssl = SSL_new(ctx);
  const int fd = connect_to(port);
  timeval tv{5, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  SSL_set_fd(ssl, fd);
  const std::string suite = SSL_connect(ssl) == 1 ? SSL_get_cipher_name(ssl) : "";
  SSL_free(ssl);
  SSL_CTX_free(ctx);
  ::close(fd);
  return suite;
}

// TLS 1.2 with ECDHE and AEAD suites only, in the server's order (not the client's), and no
// TLS-level compression.
TEST_F(HttpFrontTls, Tls12TakesOnlyEcdheAeadSuitesInTheServersOrder) {
  Front f(quick_limits(), 2, {cert_, key_});
  EXPECT_EQ(tls12_suite(f.port(),
                        "ECDHE-ECDSA-CHACHA20-POLY1305:ECDHE-ECDSA-AES256-GCM-SHA384:"
                        "ECDHE-ECDSA-AES128-GCM-SHA256"),
            "ECDHE-ECDSA-AES128-GCM-SHA256");
  EXPECT_EQ(tls12_suite(f.port(), "ECDHE-ECDSA-CHACHA20-POLY1305"),
            "ECDHE-ECDSA-CHACHA20-POLY1305");
  EXPECT_EQ(tls12_suite(f.port(), "ECDHE-ECDSA-AES256-GCM-SHA384"),
            "ECDHE-ECDSA-AES256-GCM-SHA384");
  for (const char* cbc :
       {"ECDHE-ECDSA-AES128-SHA", "ECDHE-ECDSA-AES256-SHA384", "ECDHE-ECDSA-AES128-SHA256"})
    EXPECT_EQ(tls12_suite(f.port(), cbc), "") << cbc;
  SSL_CTX* ctx = front::load_tls_context({cert_, key_});
  ASSERT_TRUE(ctx);
  EXPECT_TRUE(SSL_CTX_get_options(ctx) & SSL_OP_NO_COMPRESSION);
  EXPECT_TRUE(SSL_CTX_get_options(ctx) & SSL_OP_CIPHER_SERVER_PREFERENCE);
  SSL_CTX_free(ctx);
}

TEST_F(HttpFrontTls, AStalledHandshakeTimesOut) {
  Front f(quick_limits(), 1, {cert_, key_});
  const int fd = connect_to(f.port());
  bool closed = false;
  read_until_closed(fd, 4s, &closed);
  EXPECT_TRUE(closed);
  ::close(fd);
}

TEST_F(HttpFrontTls, BadFilesAreRefusedWithTheReason) {
  try {
    HttpFront front(quick_limits(), 1, {key_, key_});
    FAIL() << "a key is not a certificate";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("certificate"), std::string::npos) << e.what();
  }
  EXPECT_THROW(HttpFront(quick_limits(), 1, {cert_, ""}), Error);
}

}  // namespace
}  // namespace hbake::service
