// A height field as the bytes of a 16-bit PNG: what the service tests upload.
#pragma once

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

}  // namespace hbake::test
