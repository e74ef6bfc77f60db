// Decoding height maps (OpenImageIO). The only place besides map_writer that touches OIIO.
//
// Error contract: every failure throws hbake::Error with
//   invalid_image      - not an image, truncated data, zero width or height;
//   unsupported_image  - a channel that does not exist, a layout we cannot read;
//   image_too_large    - width, height or width*height over the limits (checked from the header,
//                        before any pixel is decoded);
//   non_finite         - NaN or Inf in the chosen channel; the message names the first bad texel
//                        as "(x, y)" in image coordinates (column, row from the top);
//   io                 - the file cannot be opened.
// The message always names the file (or the name hint for in-memory data).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <string>

#include "common/height_field.hpp"

namespace hbake::io {

struct ReadOptions {
  // "auto": 1-2 channels -> channel 0; 3-4 channels -> Rec.709 luminance of R,G,B.
  // Otherwise a channel index "0".."3" or a name "R", "G", "B", "A", "Y".
  std::string channel = "auto";
  std::int64_t max_pixels = std::int64_t{1} << 28;  // 16384 x 16384
  int max_dimension = 65536;
  // Called with the image's size once its header is read and checked, before any pixel is
  // decoded; it throws to refuse the image (a bake too large for its device).
  std::function<void(int width, int height)> check_size;
};

// Integer images become v / (2^bits - 1) in [0,1]; float images are returned unchanged.
// No colour transform is applied (height is data, even in an sRGB-tagged PNG).
HeightField read_height_file(const std::string& path, const ReadOptions& options = {});

// Same contract for an encoded image held in memory (an upload). `name_hint` carries the
// extension OIIO uses to pick a decoder when the content is ambiguous ("height.png").
HeightField read_height_memory(std::span<const std::byte> data, const std::string& name_hint,
                               const ReadOptions& options = {});

}  // namespace hbake::io
