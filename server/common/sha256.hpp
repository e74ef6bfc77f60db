#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <string_view>

namespace hbake {

// Lower-case hex SHA-256 of a byte range.
std::string sha256_hex(std::span<const std::byte> data);
std::string sha256_hex(std::string_view text);
// Lower-case hex SHA-256 of a file's bytes, read 1 MiB at a time. Error(io) when it cannot be
// read.
std::string sha256_file_hex(const std::string& path);
// Lower-case hex HMAC-SHA256 (RFC 2104) of `message` under `key`.
std::string hmac_sha256_hex(std::string_view key, std::string_view message);

}  // namespace hbake
