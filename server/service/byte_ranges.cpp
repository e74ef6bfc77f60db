#include "service/byte_ranges.hpp"

#include <algorithm>
#include <cctype>
#include <limits>
#include <utility>

namespace hbake::service {
namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

bool is_bytes_unit(std::string_view unit) {
  constexpr std::string_view kBytes = "bytes";
  return unit.size() == kBytes.size() &&
         std::equal(unit.begin(), unit.end(), kBytes.begin(), [](char a, char b) {
           return std::tolower(static_cast<unsigned char>(a)) == b;
         });
}

// 1*DIGIT as a number, saturating: a first-pos past any file is unsatisfiable and a last-pos
// past it is clamped, so neither needs its exact value (and none overflows).
bool digits(std::string_view s, std::uint64_t& out) {
  if (s.empty()) return false;
  constexpr std::uint64_t kMax = std::numeric_limits<std::uint64_t>::max();
  out = 0;
  for (const char c : s) {
    if (c < '0' || c > '9') return false;
    const auto d = static_cast<std::uint64_t>(c - '0');
    out = out > (kMax - d) / 10 ? kMax : out * 10 + d;
  }
  return true;
}

RangeAnswer refused(std::string reason) {
  RangeAnswer a;
  a.kind = RangeAnswer::Kind::unsatisfiable;
  a.reason = std::move(reason);
  return a;
}

}  // namespace

RangeAnswer answer_range(std::string_view range, std::uint64_t size) {
  range = trim(range);
  const auto eq = range.find('=');
  // No Range, or a unit we do not serve: the whole file (RFC 9110 14.2: ignored).
  if (range.empty() || eq == std::string_view::npos || !is_bytes_unit(range.substr(0, eq)))
    return {};
  constexpr const char* kSyntax =
      "Range must be bytes=FIRST-[LAST] or bytes=-SUFFIX (RFC 9110 14.1.2)";
  std::string_view set = range.substr(eq + 1);
  int count = 0;
  bool suffix = false, open_end = false;
  std::uint64_t first = 0, last = 0;
  while (true) {
    const auto comma = set.find(',');
    const std::string_view spec = trim(set.substr(0, comma));
    if (!spec.empty()) {  // empty list elements do not count (RFC 9110 5.6.1)
      const auto dash = spec.find('-');
      if (dash == std::string_view::npos) return refused(kSyntax);
      const std::string_view a = spec.substr(0, dash), b = spec.substr(dash + 1);
      std::uint64_t x = 0, y = 0;
      const bool is_suffix = a.empty();
      if (is_suffix ? !digits(b, y) : !digits(a, x) || (!b.empty() && !digits(b, y)))
        return refused(kSyntax);
      if (!is_suffix && !b.empty() && y < x)
        return refused("byte range " + std::string(spec) + " ends before it starts");
      if (count++ == 0) {
        suffix = is_suffix;
        open_end = !is_suffix && b.empty();
        first = x;
        last = y;
      }
    }
    if (comma == std::string_view::npos) break;
    set.remove_prefix(comma + 1);
  }
  if (count == 0) return refused(kSyntax);
  if (count > 1) return {};  // several ranges: the whole file, 200 (see byte_ranges.hpp)
  const std::string of = " of the " + std::to_string(size) + "-byte file";
  RangeAnswer a;
  a.kind = RangeAnswer::Kind::partial;
  if (suffix) {
    if (last == 0 || size == 0) return refused("the range asks for no byte" + of);
    a.length = std::min(last, size);
    a.first = size - a.length;
    return a;
  }
  if (first >= size)
    return refused("the range starts at byte " + std::to_string(first) + ", past the end" + of);
  a.first = first;
  a.length = (open_end ? size - 1 : std::min(last, size - 1)) - first + 1;
  return a;
}

std::string content_range(const RangeAnswer& a, std::uint64_t size) {
  if (a.kind != RangeAnswer::Kind::partial) return "bytes */" + std::to_string(size);
  return "bytes " + std::to_string(a.first) + "-" + std::to_string(a.first + a.length - 1) + "/" +
         std::to_string(size);
}

}  // namespace hbake::service
