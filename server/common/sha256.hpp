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

}  // namespace hbake
