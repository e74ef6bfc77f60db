// A Range request header (RFC 9110 14) against a file of known length, decided the way the file
// routes answer it (api_files.cpp): one satisfiable byte range is served 206; a request for
// several ranges is answered 200 with the whole file (a server may ignore Range, 14.2, and
// multipart/byteranges is not worth its cost here); an invalid or unsatisfiable range set is
// 416 with `Content-Range: bytes */LEN`; a unit other than bytes is ignored.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace hbake::service {

struct RangeAnswer {
  enum class Kind {
    whole,         // 200 with every byte (no Range, another unit, several ranges)
    partial,       // 206 with bytes [first, first + length)
    unsatisfiable  // 416 (invalid syntax, or no byte of the file asked for)
  } kind = Kind::whole;
  std::uint64_t first = 0, length = 0;  // partial only
  std::string reason;                   // unsatisfiable only: why, for the error body
};

// `range`: the Range header's value (empty: none sent); `size`: the file's length.
RangeAnswer answer_range(std::string_view range, std::uint64_t size);

// "bytes FIRST-LAST/SIZE" for a partial answer, "bytes */SIZE" for a 416.
std::string content_range(const RangeAnswer& a, std::uint64_t size);

}  // namespace hbake::service
