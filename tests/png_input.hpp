// A height field as the bytes of a 16-bit PNG: what the service tests upload; and a PNG that
// is only a header, for refusals that must come before any pixel is decoded.
#pragma once

#include <cstdint>
#include <string>

#include "common/height_field.hpp"
#include "io/map_writer.hpp"

namespace hbake::test {

inline std::string png16_of(const HeightField& f) {
  MapImage m;
  m.name = "height";
  m.width = f.width;
  m.height = f.height;
  m.channel_names = {"Y"};
  m.pixels = f.values;
  io::WriteOptions w;
  w.format = io::FileFormat::png16;
  const auto bytes = io::encode_map(m, w);
  return {reinterpret_cast<const char*>(bytes.data()), bytes.size()};
}

// A PNG whose header says `side` x `side`, 16-bit grey, with one short IDAT: a file that opens
// and is refused (or fails) only once its pixels are read.
inline std::string png16_header_only(std::uint32_t side) {
  const auto crc32 = [](const std::string& bytes) {
    std::uint32_t c = 0xffffffffu;
    for (unsigned char b : bytes) {
      c ^= b;
      for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return c ^ 0xffffffffu;
  };
  const auto be32 = [](std::uint32_t v) {
    return std::string{static_cast<char>(v >> 24), static_cast<char>(v >> 16),
                       static_cast<char>(v >> 8), static_cast<char>(v)};
  };
  const auto chunk = [&](const std::string& type, const std::string& data) {
    return be32(static_cast<std::uint32_t>(data.size())) + type + data + be32(crc32(type + data));
  };
  const std::string ihdr = be32(side) + be32(side) + std::string("\x10\x00\x00\x00\x00", 5);
  const std::string idat("\x78\x9c\x63\x00\x00\x00\x01\x00\x01", 9);  // zlib of one 0 byte
  return std::string("\x89PNG\r\n\x1a\n", 8) + chunk("IHDR", ihdr) + chunk("IDAT", idat) +
         chunk("IEND", "");
}

}  // namespace hbake::test
