#include "service/front_head.hpp"

#include <algorithm>
#include <cctype>
#include <string_view>
#include <utility>
#include <vector>

namespace hbake::service::front {
namespace {

// RFC 9110 5.6.2.
bool is_tchar(unsigned char c) {
  return std::isalnum(c) ||
         std::string_view("!#$%&'*+-.^_`|~").find(static_cast<char>(c)) != std::string_view::npos;
}

bool is_token(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(),
                                   [](char c) { return is_tchar(static_cast<unsigned char>(c)); });
}

// A control byte other than HTAB (RFC 9110 5.5: NUL, CR and LF must be refused; the other CTLs
// are not field content either).
bool is_ctl(unsigned char c) {
  return (c < 0x20 && c != '\t') || c == 0x7f;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::optional<std::string> check_request_line(std::string_view line) {
  const auto sp1 = line.find(' ');
  const auto sp2 = sp1 == std::string_view::npos ? sp1 : line.find(' ', sp1 + 1);
  if (sp2 == std::string_view::npos || line.find(' ', sp2 + 1) != std::string_view::npos)
    return "the request line must be METHOD SP TARGET SP VERSION, with single spaces";
  if (!is_token(line.substr(0, sp1))) return "the method is not a token (RFC 9110 9.1)";
  const std::string_view target = line.substr(sp1 + 1, sp2 - sp1 - 1);
  const std::string_view version = line.substr(sp2 + 1);
  if (target.empty() || version.empty())
    return "the request line must be METHOD SP TARGET SP VERSION, with single spaces";
  for (const char c : line)
    if (is_ctl(static_cast<unsigned char>(c)) || c == '\t')
      return "the request line holds a control byte";
  return std::nullopt;
}

}  // namespace

std::optional<std::string> check_head(std::string& buf, std::size_t from, std::size_t& end,
                                      TakenFields& taken) {
  const std::string_view head(buf.data() + from, end - from);
  // Every line ends in CRLF; a CR or LF anywhere else is refused (RFC 9112 2.2: the library
  // skipped a bare-LF line unseen, a field a proxy in front of us may have read).
  std::vector<std::pair<std::size_t, std::size_t>> drop;  // [start, length) in buf
  int content_lengths = 0;
  bool chunked_or_other_coding = false;
  std::vector<std::string> singletons;
  std::optional<std::string> range;
  std::size_t at = 0;
  for (bool request_line = true;; request_line = false) {
    const auto eol = head.find("\r\n", at);
    if (eol == std::string_view::npos) return "the head does not end in CRLF CRLF";
    const std::string_view line = head.substr(at, eol - at);
    if (line.find_first_of("\r\n") != std::string_view::npos)
      return "a line of the head ends in a bare CR or LF (lines end in CRLF)";
    const std::size_t line_start = at;
    at = eol + 2;
    if (request_line) {
      if (auto why = check_request_line(line)) return why;
      continue;
    }
    if (line.empty()) break;  // the end of the head
    if (line.front() == ' ' || line.front() == '\t')
      return "a header field line starts with whitespace (obsolete line folding, RFC 9112 5.2)";
    const auto colon = line.find(':');
    if (colon == std::string_view::npos) return "a header field line has no colon";
    const std::string_view name = line.substr(0, colon);
    if (!is_token(name)) {
      const std::string_view bare = trim(name);
      if (bare.size() != name.size() && is_token(bare))
        return "whitespace between the field name '" + std::string(bare) +
               "' and its colon (RFC 9112 5.1)";
      return "a header field name is not a token (RFC 9110 5.1)";
    }
    const std::string_view value = trim(line.substr(colon + 1));
    if (std::any_of(value.begin(), value.end(),
                    [](char c) { return is_ctl(static_cast<unsigned char>(c)); }))
      return "the header field '" + std::string(name) + "' holds a NUL or control byte";
    const std::string key = lower(name);
    if (key == "content-length" || key == "host" || key == "authorization" || key == "range") {
      if (std::find(singletons.begin(), singletons.end(), key) != singletons.end())
        return "the header field '" + std::string(name) + "' is given twice";
      singletons.push_back(key);
    }
    if (key == "content-length") {
      ++content_lengths;
      if (value.empty() ||
          !std::all_of(value.begin(), value.end(), [](char c) { return c >= '0' && c <= '9'; }))
        return "Content-Length must be a whole number of bytes";
    } else if (key == "transfer-encoding") {
      chunked_or_other_coding = true;
    } else if (key == "range") {
      range = std::string(value);
      drop.emplace_back(from + line_start, line.size() + 2);
    } else if (key == "accept-encoding") {
      drop.emplace_back(from + line_start, line.size() + 2);
    }
  }
  // Both: which one frames the body is where a proxy and this server can disagree (request
  // smuggling); RFC 9112 6.1 lets a server refuse it.
  if (content_lengths > 0 && chunked_or_other_coding)
    return "both Content-Length and Transfer-Encoding (RFC 9112 6.1)";
  for (auto it = drop.rbegin(); it != drop.rend(); ++it) {
    buf.erase(it->first, it->second);
    end -= it->second;
  }
  taken.range = std::move(range);
  return std::nullopt;
}

std::string head_refusal(const std::string& why) {
  std::string message;
  for (const char c : why) {  // our own text and token bytes; escaped all the same
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\')
      message += std::string("\\") + c;
    else if (u >= 0x20 && u < 0x7f)
      message += c;
  }
  const std::string body =
      R"({"error":{"code":"malformed_request","message":")" + message + R"("}})";
  return "HTTP/1.1 400 Bad Request\r\nContent-Type: application/json\r\nContent-Length: " +
         std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body;
}

}  // namespace hbake::service::front
