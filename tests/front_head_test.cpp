// The HTTP front's check of a request head before the library parses it
// (server/service/front_head.hpp): what is refused and what is let through.
#include "service/front_head.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace hbake::service::front {
namespace {

TEST(RequestHead, WhatTheRfcAllowsPasses) {
  for (const std::string head :
       {"GET /x HTTP/1.1\r\n\r\n", "GET /x?a=b%20c HTTP/1.1\r\nHost: a\r\nX: \t a\tb \t\r\n\r\n",
        "POST /x HTTP/1.1\r\nContent-Length: 12\r\nX:\r\n\r\n",
        "GET /x HTTP/1.1\r\nX: caf\xc3\xa9\r\n\r\n", "FOO /x HTTP/1.1\r\n\r\n",
        "GET /\xff HTTP/1.1\r\n\r\n"}) {
    const auto refusal = check_head(head);
    EXPECT_FALSE(refusal) << head << ": " << *refusal;
  }
}

TEST(RequestHead, WhatRfc9112RefusesIsRefused) {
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
    EXPECT_TRUE(check_head(head)) << head;
  }
  EXPECT_NE(check_head("GET /x HTTP/1.1\r\nContent-Length : 5\r\n\r\n")->find("Content-Length"),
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
