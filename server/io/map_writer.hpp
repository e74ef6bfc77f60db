// Encoding baked maps (OpenImageIO), always to memory: callers write the bytes atomically and
// hash them. Error contract: hbake::Error(io) with OIIO's message on any encoder failure.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "common/height_field.hpp"

namespace hbake::io {

enum class FileFormat { exr, png16, tiff16 };
enum class PixelType { half, float32 };

struct WriteOptions {
  FileFormat format = FileFormat::exr;
  PixelType pixel_type = PixelType::half;  // EXR only
  std::string compression = "zip";         // EXR only: none, zip, zips, piz (lossless)
};

// EXR: one part, the map's channel names, signed values as is, every MapImage::attributes entry
// as a string attribute. PNG16/TIFF16: uint16, signed maps offset-encoded 0.5 v + 0.5, unsigned
// maps as is, both clamped to [0,1] (NaN becomes 0); channels beyond 4 are rejected with
// Error(invalid_spec). PNG keeps the attributes as text chunks and says its values are linear
// (a gAMA chunk of 1.0, oiio:ColorSpace "Linear"; no sRGB chunk); TIFF packs them as JSON into
// ImageDescription. The bytes are a pure function of the inputs (no time stamp, and no empty
// capDate, unless attributes carry "DateTime"), so equal bakes hash equal. A compression outside the lossless list is Error(invalid_spec); a MapImage
// whose sizes disagree (or with empty or duplicate channel names) is Error(internal).
std::vector<std::byte> encode_map(const MapImage& map, const WriteOptions& options = {});

// File extension for a format, with the dot: ".exr", ".png", ".tif".
const char* file_extension(FileFormat format);

// Decodes an encoded map (the inverse of encode_map, for tests, previews and format conversion):
// every channel as float, interleaved, with the file's channel names; integer files normalised
// v / (2^bits - 1) and NOT offset-decoded (is_signed stays false: the file does not say); every
// string attribute of the header in `attributes`, including the ones the format adds itself
// ("compression", "oiio:ColorSpace", ...). `name` is the stem of `name_hint`. Same decoder, limits
// (ReadOptions defaults) and error contract as read_height_memory, except that non-finite values
// are returned as stored. Defined in height_reader.cpp, beside the rest of the decoding code.
MapImage decode_map(std::span<const std::byte> data, const std::string& name_hint);

}  // namespace hbake::io
