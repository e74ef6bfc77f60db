// The one error type every layer throws. The boundary (CLI main, HTTP handler, worker thread)
// maps `code` to an exit status or HTTP status exactly once.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

namespace hbake {

enum class ErrorCode {
  invalid_spec,       // a spec field is missing, of the wrong type or out of range (field names it)
  invalid_option,     // a daemon option out of range or contradicting another (field: the flag)
  invalid_image,      // not an image, truncated, zero size
  unsupported_image,  // an image format or layout we do not read
  image_too_large,    // over the pixel or dimension limit (checked from the header)
  non_finite,         // NaN or Inf in the height data
  io,                 // a file could not be read or written
  insufficient_storage,  // a write failed for lack of space (ENOSPC, EDQUOT, SQLITE_FULL)
  device,                // OpenCL failure
  no_device,             // no device matches the request
  canceled,              // the cancel token was set
  internal,
};

const char* error_code_name(ErrorCode code);

class Error : public std::runtime_error {
 public:
  Error(ErrorCode code, std::string message, std::string field = {})
      : std::runtime_error(std::move(message)), code_(code), field_(std::move(field)) {}

  ErrorCode code() const { return code_; }
  const std::string& field() const { return field_; }

 private:
  ErrorCode code_;
  std::string field_;
};

// Bytes from an input (a chunk name, a decoder's message, a filename) as text safe for a terminal,
// a log line and a JSON body: printable ASCII (0x20-0x7e) kept, every other byte as "\xNN" (lower
// case hex). Idempotent: printable text comes back unchanged, so a boundary may apply it again.
std::string printable(std::string_view bytes);

// The Error for `errno` after a failed file call: "<what> '<path>': <strerror>", a full disk or
// quota (ENOSPC, EDQUOT) insufficient_storage (the service answers 507), anything else io.
[[noreturn]] void throw_file_error(const std::string& what, const std::string& path);

}  // namespace hbake
