// The HTTP front's check of a request head before the library parses it
// (server/service/front_head.hpp): what is refused, what is let through, and the fields it takes
// out (Range, Accept-Encoding).
#include "service/front_head.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace hbake::service::front {
namespace {

// check_head on `head` (which must end in CRLF CRLF) followed by `rest`, as in a buffer.
struct Checked {
  std::optional<std::string> refusal;
  std::string buf;
  std::size_t end = 0;
  TakenFields taken;
};
Checked check(const std::string& head, const std::string& rest = "") {
  Checked c;
  c.buf = "left over" + head + rest;
  c.end = 9 + head.size();
  c.refusal = check_head(c.buf, 9, c.end, c.taken);
  return c;
}

TEST(RequestHead, RangeAndAcceptEncodingAreTakenOut) {
  const Checked c = check(
      "GET /x HTTP/1.1\r\nHost: a\r\nrange: bytes=0-9\r\nAccept-Encoding: gzip, br\r\n"
      "X-Kept: 1\r\n\r\n",
      "NEXT");
  ASSERT_FALSE(c.refusal) << *c.refusal;
  EXPECT_EQ(c.buf, "left overGET /x HTTP/1.1\r\nHost: a\r\nX-Kept: 1\r\n\r\nNEXT");
  EXPECT_EQ(c.buf.substr(c.end), "NEXT");
  ASSERT_TRUE(c.taken.range);
  EXPECT_EQ(*c.taken.range, "bytes=0-9");
  EXPECT_FALSE(check("GET /x HTTP/1.1\r\nHost: a\r\n\r\n").taken.range);
}

TEST(RequestHead, WhatTheRfcAllowsPasses) {
  for (const std::string head :
       {"GET /x HTTP/1.1\r\n\r\n", "GET /x?a=b%20c HTTP/1.1\r\nHost: a\r\nX: \t a\tb \t\r\n\r\n",
        "POST /x HTTP/1.1\r\nContent-Length: 12\r\nX:\r\n\r\n",
        "GET /x HTTP/1.1\r\nX: caf\xc3\xa9\r\n\r\n", "FOO /x HTTP/1.1\r\n\r\n",
        "GET /\xff HTTP/1.1\r\n\r\n"}) {
    const Checked c = check(head);
    EXPECT_FALSE(c.refusal) << head << ": " << *c.refusal;
    EXPECT_EQ(c.buf, "left over" + head);
  }
}

TEST(RequestHead, WhatRfc9112RefusesIsRefusedAndLeftAsItWas) {
  const std::string nul(1, '\0');
  for (const std::string& head : std::vector<std::string>{
           "GET /x HTTP/1.1\r\nContent-Length : 5\r\n\r\n",
           "GET /x HTTP/1.1\r\nHost: a\r\nX: a" + nul + "b\r\n\r\n",
           "GET /x HTTP/1.1\r\nX: \x01\r\n\r\n",
           "GET /x HTTP/1.1\r\nX\x7f: 1\r\n\r\n",
           "GET /x HTTP/1.1\r\nX: a\r\n\tb\r\n\r\n",
           "GET /x HTTP/1.1\r\nX: a\nY: b\r\n\r\n",
           "GET /x HTTP/1.1\r\nX: a\rb\r\n\r\n",
           "GET /x HTTP/1.1\r\nno colon\r\n\r\n",
           "GET /x HTTP/1.1\r\nContent-Length: 1\r\ncontent-length: 1\r\n\r\n",
           "GET /x HTTP/1.1\r\nContent-Length: 0x5\r\n\r\n",
           "GET /x HTTP/1.1\r\nContent-Length:\r\n\r\n",
           "GET /x HTTP/1.1\r\nContent-Length: 5\r\nTransfer-Encoding: chunked\r\n\r\n",
           "GET /x HTTP/1.1\r\nRange: bytes=0-1\r\nRange: bytes=2-3\r\n\r\n",
           "GET /x HTTP/1.1\r\nHost: a\r\nHost: a\r\n\r\n",
           "GET  /x HTTP/1.1\r\n\r\n",
           "GET /x HTTP/1.1 \r\n\r\n",
           "GET /x\r\n\r\n",
           "GET\t/x HTTP/1.1\r\n\r\n",
           "G\"T /x HTTP/1.1\r\n\r\n",
           "\xff\xfe /x HTTP/1.1\r\n\r\n",
           "\r\n\r\n",
           "GET /a" + nul + "b HTTP/1.1\r\n\r\n",
       }) {
    const Checked c = check(head + "", "NEXT");
    EXPECT_TRUE(c.refusal) << head;
    EXPECT_EQ(c.buf, "left over" + head + "NEXT") << head;
  }
  EXPECT_NE(check("GET /x HTTP/1.1\r\nContent-Length : 5\r\n\r\n").refusal->find("Content-Length"),
            std::string::npos);
}

TEST(RequestHead, TheRefusalIsA400WithAJsonErrorAndClosesTheConnection) {
  const std::string a = head_refusal("the \"quoted\" reason\x01");
  EXPECT_EQ(a.rfind("HTTP/1.1 400 Bad Request\r\n", 0), 0u);
  EXPECT_NE(a.find("\r\nConnection: close\r\n"), std::string::npos);
  const std::string body = a.substr(a.find("\r\n\r\n") + 4);
  EXPECT_EQ(body, R"({"error":{"code":"malformed_request","message":"the \"quoted\" reason"}})");
  EXPECT_NE(a.find("Content-Length: " + std::to_string(body.size()) + "\r\n"), std::string::npos);
}

}  // namespace
}  // namespace hbake::service::front
