#include "service/front_body.hpp"

#include <algorithm>
#include <cctype>
#include <functional>
#include <string_view>

namespace hbake::service::front {
namespace {

bool named(std::string_view line, std::string_view name) {
  if (line.size() <= name.size() || line[name.size()] != ':') return false;
  for (std::size_t i = 0; i < name.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(line[i])) != name[i]) return false;
  return true;
}

std::string_view value_of(std::string_view line, std::size_t name_size) {
  std::string_view v = line.substr(name_size + 1);
  while (!v.empty() && (v.front() == ' ' || v.front() == '\t')) v.remove_prefix(1);
  while (!v.empty() && (v.back() == ' ' || v.back() == '\t')) v.remove_suffix(1);
  return v;
}

std::optional<std::size_t> digits(std::string_view v) {
  if (v.empty() || v.size() > 18) return std::nullopt;
  std::size_t n = 0;
  for (char ch : v) {
    if (ch < '0' || ch > '9') return std::nullopt;
    n = n * 10 + static_cast<std::size_t>(ch - '0');
  }
  return n;
}

}  // namespace

HeadFacts scan_head_facts(const std::string& buf, std::size_t from, std::size_t end) {
  HeadFacts out;
  int lengths = 0;
  bool chunked = false;
  const std::string_view head(buf.data() + from, end - from);
  std::size_t at = head.find("\r\n");  // past the request line
  while (at != std::string_view::npos && at + 2 < head.size()) {
    const std::size_t begin = at + 2;
    const std::size_t stop = head.find("\r\n", begin);
    if (stop == std::string_view::npos || stop == begin) break;
    const std::string_view line = head.substr(begin, stop - begin);
    if (named(line, "content-length")) {
      ++lengths;
      out.length = digits(value_of(line, 14));
    } else if (named(line, "authorization")) {
      out.credential = std::hash<std::string_view>{}(value_of(line, 13)) | 1;  // never 0
    } else if (named(line, "transfer-encoding")) {
      chunked = true;
    } else if (named(line, "expect")) {
      std::string v(value_of(line, 6));
      std::transform(v.begin(), v.end(), v.begin(),
                     [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
      if (v == "100-continue") {
        out.expect_begin = from + begin;
        out.expect_size = stop + 2 - begin;
      }
    }
    at = stop;
  }
  if (lengths != 1 || chunked) out.length.reset();
  return out;
}

}  // namespace hbake::service::front
