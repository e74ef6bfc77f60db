#include "common/error.hpp"

#include <cerrno>
#include <cstring>

namespace hbake {

const char* error_code_name(ErrorCode code) {
  switch (code) {
    case ErrorCode::invalid_spec:
      return "invalid_spec";
    case ErrorCode::invalid_option:
      return "invalid_option";
    case ErrorCode::invalid_image:
      return "invalid_image";
    case ErrorCode::unsupported_image:
      return "unsupported_image";
    case ErrorCode::image_too_large:
      return "image_too_large";
    case ErrorCode::non_finite:
      return "non_finite";
    case ErrorCode::io:
      return "io";
    case ErrorCode::insufficient_storage:
      return "insufficient_storage";
    case ErrorCode::device:
      return "device";
    case ErrorCode::no_device:
      return "no_device";
    case ErrorCode::canceled:
      return "canceled";
    case ErrorCode::internal:
      return "internal";
  }
  return "internal";
}

std::string printable(std::string_view bytes) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  out.reserve(bytes.size());
  for (const char ch : bytes) {
    const auto c = static_cast<unsigned char>(ch);
    if (c >= 0x20 && c <= 0x7e) {
      out.push_back(ch);
    } else {
      out += "\\x";
      out.push_back(kHex[c >> 4]);
      out.push_back(kHex[c & 15]);
    }
  }
  return out;
}

void throw_file_error(const std::string& what, const std::string& path) {
  const int err = errno;
  throw Error(err == ENOSPC || err == EDQUOT ? ErrorCode::insufficient_storage : ErrorCode::io,
              what + " '" + path + "': " + std::strerror(err));
}

}  // namespace hbake
