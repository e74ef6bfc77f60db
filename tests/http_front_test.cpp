// The HTTP front (server/service/http_front.hpp) in process, on loopback, with a few plain
// routes: who holds a thread, deadlines, keep-alive, pipelining, Connection: close, TLS.
#include "service/http_front.hpp"

#include <arpa/inet.h>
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
#include <functional>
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

// A front with its own serving thread. `/file` answers with the bytes of `file` as the daemon's
// file routes do: left to the front (HttpFront::send_file).
class Front {
 public:
  explicit Front(FrontLimits limits, int handlers = 2, const TlsFiles& tls = {}, fs::path file = {})
      : front_(limits, handlers, tls), file_(std::move(file)) {
    ::signal(SIGPIPE, SIG_IGN);
    front_.Get("/file", [this](const httplib::Request& req, httplib::Response& res) {
      const auto size = fs::file_size(file_);
      res.set_header("Content-Length", std::to_string(size));
      if (HttpFront::send_file(req, file_, 0, size)) {
        res.set_header("Content-Type", "application/octet-stream");
        return;
      }
      res.headers.erase("Content-Length");
      if (req.method == "HEAD") return res.set_content("", "application/octet-stream");
      res.status = 500;
      res.set_content("send_file refused a GET on a socket", "text/plain");
    });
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
  fs::path file_;
  int port_ = 0;
  std::thread thread_;
};

// A file of `size` bytes whose every byte says where it is (byte i is i * 7 mod 251).
fs::path patterned_file(const std::string& name, std::size_t size) {
  const fs::path p =
      fs::temp_directory_path() / ("hbake-front-" + std::to_string(::getpid()) + "-" + name);
  std::string bytes(size, '\0');
  for (std::size_t i = 0; i < size; ++i) bytes[i] = static_cast<char>(i * 7 % 251);
  std::FILE* f = std::fopen(p.c_str(), "wb");
  std::fwrite(bytes.data(), 1, bytes.size(), f);
  std::fclose(f);
  return p;
}

bool is_patterned(std::string_view bytes) {
  for (std::size_t i = 0; i < bytes.size(); ++i)
    if (bytes[i] != static_cast<char>(i * 7 % 251)) return false;
  return true;
}

// A loopback connection to `port`; `rcvbuf` > 0 sets the receive buffer before connecting (so
// the window the server sees is small from the start), `from` binds a source address. -1 when
// it cannot connect.
int connect_to(int port, int rcvbuf = 0, const char* from = nullptr) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (rcvbuf > 0) ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  if (from) {
    sockaddr_in me{};
    me.sin_family = AF_INET;
    ::inet_pton(AF_INET, from, &me.sin_addr);
    ::bind(fd, reinterpret_cast<sockaddr*>(&me), sizeof me);
  }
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

// A socket that takes little: a 4 KiB receive buffer.
int connect_small_window(int port, const char* from = nullptr) {
  return connect_to(port, 4096, from);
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

// The slowest of `probes` fresh clients' GET /hello (each after `before`), in seconds; a probe
// that gets no answer within 5 s counts as 5 s and fails the test.
double slowest_hello(Front& f, int probes, const std::function<void()>& before = {}) {
  double slowest = 0;
  for (int probe = 0; probe < probes; ++probe) {
    if (before) before();
    httplib::Client c("127.0.0.1", f.port());
    c.set_read_timeout(5);
    const auto t0 = Clock::now();
    auto r = c.Get("/hello");
    slowest = std::max(slowest, std::chrono::duration<double>(Clock::now() - t0).count());
    EXPECT_TRUE(r && r->body == "hello") << "probe " << probe;
    if (!r) return 5.0;
  }
  return slowest;
}

FrontLimits quick_limits() {
  FrontLimits l;
  l.header_timeout = 1s;
  l.idle_timeout = 1s;
  l.body_grace = 1s;
  l.send_grace = 1s;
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
  EXPECT_LT(slowest_hello(f, 20,
                          [&] {
                            for (int fd : slow) send_all(fd, "X-Trickle: 1\r\n");
                          }),
            1.0)
      << "slowest of 20 probes";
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

// Slow readers cost a socket, not a thread (issue 29): 300 connections with a 4 KiB receive
// window pipeline GETs of a 16 MiB file and never read. The front sends their answers from the
// gate at their pace; with two handler threads a fresh client's GET answers at once, no handler
// is held, and the gate holds their answers (sending).
TEST(HttpFront, SlowReadersHoldNoHandlerThread) {
  const fs::path file = patterned_file("slow-readers", 16 << 20);
  FrontLimits l = quick_limits();
  l.send_grace = 60s;  // the readers stay slow for the whole test: no deadline relief
  l.idle_timeout = 60s;
  Front f(l, 2, {}, file);
  std::vector<int> slow;
  const std::string three =
      "GET /file HTTP/1.1\r\nHost: x\r\n\r\n"
      "GET /file HTTP/1.1\r\nHost: x\r\n\r\n"
      "GET /file HTTP/1.1\r\nHost: x\r\n\r\n";
  for (int i = 0; i < 300; ++i) {
    const int fd = connect_small_window(f.port());
    ASSERT_GE(fd, 0);
    send_all(fd, three);
    slow.push_back(fd);
  }
  for (int i = 0; i < 500 && f.front().stats().sending < 300; ++i)
    std::this_thread::sleep_for(10ms);
  EXPECT_EQ(f.front().stats().sending, 300) << "every slow reader's answer is the gate's to send";
  const double slowest = slowest_hello(f, 20);
  std::printf("GET beside 300 slow readers: slowest of 20 %.3f s\n", slowest);
  EXPECT_LT(slowest, 1.0);
  for (int i = 0; i < 200 && f.front().stats().in_handler > 0; ++i)
    std::this_thread::sleep_for(10ms);
  EXPECT_EQ(f.front().stats().in_handler, 0);
  for (int fd : slow) ::close(fd);
  fs::remove(file);
}

// A reader slower than --min-send-rate is cut off once the grace is over, mid-answer; one that
// reads keeps its connection, gets every byte in order and its pipelined request after.
TEST(HttpFront, AReaderSlowerThanTheMinimumSendRateIsCutOff) {
  const fs::path file = patterned_file("min-send-rate", 16 << 20);
  FrontLimits l = quick_limits();
  l.min_send_bytes_per_second = 1 << 20;  // 1 MiB/s after a 1 s grace
  Front f(l, 1, {}, file);
  const int fd = connect_small_window(f.port());
  send_all(fd, "GET /file HTTP/1.1\r\nHost: x\r\n\r\n");
  // It takes nothing. What the kernel's buffers took counts as sent (a few MiB on loopback), so
  // the cut comes at 1 s + that much at 1 MiB/s: within 12 s, with most of the file unsent.
  const auto t0 = Clock::now();
  while (f.front().stats().timed_out < 1 && Clock::now() - t0 < 12s)
    std::this_thread::sleep_for(20ms);
  std::printf("a reader taking nothing was cut off after %.1f s\n",
              std::chrono::duration<double>(Clock::now() - t0).count());
  EXPECT_GE(f.front().stats().timed_out, 1);
  bool closed = false;
  const std::string got = read_until_closed(fd, 5s, &closed);
  EXPECT_TRUE(closed);
  EXPECT_LT(got.size(), std::size_t{16} << 20);
  ::close(fd);

  const int reader = connect_to(f.port());
  send_all(reader,
           "GET /file HTTP/1.1\r\nHost: x\r\n\r\nGET /hello HTTP/1.1\r\nHost: x\r\n"
           "Connection: close\r\n\r\n");
  const std::string all = read_until_closed(reader, 20s, &closed);
  EXPECT_TRUE(closed);
  const std::size_t head_end = all.find("\r\n\r\n");
  ASSERT_NE(head_end, std::string::npos);
  EXPECT_NE(all.substr(0, head_end).find("Content-Length: 16777216"), std::string::npos);
  const std::string_view body = std::string_view(all).substr(head_end + 4, 16 << 20);
  EXPECT_EQ(body.size(), std::size_t{16} << 20);
  EXPECT_TRUE(is_patterned(body));
  const std::string after = all.substr(std::min(all.size(), head_end + 4 + (16 << 20)));
  EXPECT_EQ(after.rfind("HTTP/1.1 200", 0), 0u) << after.substr(0, 200);
  EXPECT_NE(after.find("hello"), std::string::npos);
  ::close(reader);
  fs::remove(file);
}

// A file left to the front is the same bytes as a GET with no front in between; HEAD says its
// length and sends none; handle_bytes (no socket) makes the route send it itself.
TEST(HttpFront, FilesLeftToTheFrontAreWholeAndHeadSendsNone) {
  const fs::path file = patterned_file("whole", 300'000);
  Front f(quick_limits(), 2, {}, file);
  httplib::Client c("127.0.0.1", f.port());
  auto r = c.Get("/file");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->body.size(), 300'000u);
  EXPECT_TRUE(is_patterned(r->body));
  auto h = c.Head("/file");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200);
  EXPECT_TRUE(h->body.empty());
  const std::string in_process = f.front().handle_bytes("GET /file HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_EQ(in_process.rfind("HTTP/1.1 500", 0), 0u) << "no socket: the route sends it itself";
  fs::remove(file);
}

// Opens `n` connections and waits until the front holds them; the next one is answered 503 at
// once and closed. Returns the `n` held.
std::vector<int> hold_and_expect_503(Front& f, int n) {
  std::vector<int> held;
  for (int i = 0; i < n; ++i) held.push_back(connect_to(f.port()));
  for (int i = 0; i < 100 && f.front().stats().open < n; ++i) std::this_thread::sleep_for(10ms);
  const int extra = connect_to(f.port());
  bool closed = false;
  const std::string answer = read_until_closed(extra, 3s, &closed);
  EXPECT_EQ(answer.rfind("HTTP/1.1 503", 0), 0u) << answer;
  EXPECT_TRUE(closed);
  ::close(extra);
  return held;
}

// --max-connections-per-ip: the next connection from that address is answered 503 at once;
// another address (127.0.0.2, still loopback) is served.
TEST(HttpFront, ConnectionsFromOneAddressAreCapped) {
  FrontLimits l = quick_limits();
  l.header_timeout = 10s;
  l.max_connections_per_ip = 4;
  Front f(l);
  std::vector<int> held = hold_and_expect_503(f, 4);
  EXPECT_EQ(f.front().stats().over_ip, 1);
  bool closed = false;
  const int other = connect_small_window(f.port(), "127.0.0.2");
  ASSERT_GE(other, 0);
  send_all(other, "GET /hello HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  const std::string served = read_until_closed(other, 3s, &closed);
  EXPECT_EQ(served.rfind("HTTP/1.1 200", 0), 0u) << served;
  ::close(other);
  ::close(held[0]);
  for (int i = 0; i < 100 && f.front().stats().open > 3; ++i) std::this_thread::sleep_for(10ms);
  const int again = connect_to(f.port());
  send_all(again, "GET /hello HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(read_until_closed(again, 3s).rfind("HTTP/1.1 200", 0), 0u) << "a freed slot is reused";
  ::close(again);
  for (std::size_t i = 1; i < held.size(); ++i) ::close(held[i]);
}

// --max-requests-per-token: requests in flight of one credential (here bodies being received)
// are capped; the next is 429 with Retry-After; another credential, or none, is served; a
// finished request frees its place.
TEST(HttpFront, RequestsInFlightOfOneCredentialAreCapped) {
  FrontLimits l = quick_limits();
  l.body_grace = 30s;
  l.header_timeout = 30s;
  l.max_requests_per_credential = 2;
  Front f(l);
  const std::string slow_post =
      "POST /echo HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer one\r\nContent-Length: 100"
      "\r\n\r\n0123456789";
  std::vector<int> held;
  for (int i = 0; i < 2; ++i) {
    held.push_back(connect_to(f.port()));
    send_all(held.back(), slow_post);
  }
  std::this_thread::sleep_for(200ms);
  const int third = connect_to(f.port());
  send_all(third, "GET /hello HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer one\r\n\r\n");
  bool closed = false;
  const std::string refused = read_until_closed(third, 3s, &closed);
  EXPECT_EQ(refused.rfind("HTTP/1.1 429", 0), 0u) << refused;
  EXPECT_NE(refused.find("Retry-After:"), std::string::npos);
  EXPECT_NE(refused.find("too_many_requests"), std::string::npos);
  EXPECT_TRUE(closed);
  ::close(third);
  httplib::Client c("127.0.0.1", f.port());
  auto other = c.Get("/hello", {{"Authorization", "Bearer two"}});
  ASSERT_TRUE(other);
  EXPECT_EQ(other->status, 200);
  auto none = c.Get("/hello");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 200);
  // One of the held bodies finishes: its place is free again.
  send_all(held[0], std::string(90, 'x'));
  const std::string echoed = read_until_closed(held[0], 1s);
  EXPECT_NE(echoed.find("100"), std::string::npos) << echoed;
  httplib::Client again("127.0.0.1", f.port());
  auto freed = again.Get("/hello", {{"Authorization", "Bearer one"}});
  ASSERT_TRUE(freed);
  EXPECT_EQ(freed->status, 200);
  EXPECT_EQ(f.front().stats().over_credential, 1);
  for (int fd : held) ::close(fd);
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
  for (int fd : hold_and_expect_503(f, 4)) ::close(fd);
  EXPECT_EQ(f.front().stats().refused, 1);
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

// A file over TLS to a reader that takes its time: the gate sends it (partial TLS writes retried
// from a moved buffer), every byte in order, and the connection then serves the next request.
TEST_F(HttpFrontTls, ASlowReaderGetsAWholeFileFromTheGate) {
  const fs::path file = patterned_file("tls-file", 8 << 20);
  Front f(quick_limits(), 1, {cert_, key_}, file);
  httplib::SSLClient c("127.0.0.1", f.port());
  c.set_ca_cert_path(cert_.c_str());
  c.enable_server_certificate_verification(true);
  c.set_keep_alive(true);
  std::string body;
  int max_sending = 0;
  auto r = c.Get("/file", [&](const char* data, std::size_t n) {
    body.append(data, n);
    max_sending = std::max(max_sending, f.front().stats().sending);
    std::this_thread::sleep_for(std::chrono::microseconds(300));
    return true;
  });
  ASSERT_TRUE(r) << httplib::to_string(r.error());
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body.size(), std::size_t{8} << 20);
  EXPECT_TRUE(is_patterned(body));
  EXPECT_EQ(max_sending, 1) << "the gate, not a handler, sent the slow part";
  auto next = c.Get("/hello");
  ASSERT_TRUE(next);
  EXPECT_EQ(next->body, "hello");
  fs::remove(file);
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
