// Decoding height maps (OpenImageIO). The only place besides map_writer that touches OIIO.
//
// Error contract: every failure throws hbake::Error with
//   invalid_image      - not an image, truncated data, zero width or height;
//   unsupported_image  - a channel that does not exist, a layout we cannot read;
//   invalid_spec       - channel "auto" on an image whose channels do not agree (field
//                        "channel"; the message says what differs and lists the choices);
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
#include <vector>

#include "common/height_field.hpp"

namespace hbake::io {

struct ReadOptions {
  // "auto": the one height channel of an image that has no other reading: a one-channel image's
  // channel, or channel 0 of an image whose colour channels (R, G, B) are equal everywhere and
  // whose alpha, if any, is constant (a grey map saved as RGB or RGBA). Any other image is
  // refused with Error(invalid_spec, field "channel") naming what differs and the choices: a
  // packed texture or a colour image has no single obvious height.
  // "Y": the image's channel named Y, else (3-4 channels) the Rec. 709 luminance of R, G, B.
  // "luminance" (not a spec choice; the albedo image): 1-2 channels -> channel 0, 3-4 channels
  // -> Rec. 709 luminance of R, G, B.
  // Otherwise a channel index "0".."3" or a name "R", "G", "B", "A".
  std::string channel = "auto";
  std::int64_t max_pixels = std::int64_t{1} << 28;  // 16384 x 16384
  int max_dimension = 65536;
  // Called with the image's size once its header is read and checked, before any pixel is
  // decoded; it throws to refuse the image (a bake too large for its device).
  std::function<void(int width, int height)> check_size;
};

// What a read found out about its image besides the heights.
struct HeightInfo {
  // The channel the heights came from, as a spec's `channel` names it (so that naming it
  // reproduces the read): "R", "G", "B", "A", "Y" (a channel named Y, or the luminance of R, G,
  // B), or the channel's index "0".."3" when it has another name.
  std::string channel;
  // What makes the maps of this input doubtful although it reads: smaller than 4 x 4 texels,
  // or every height equal. Sentences for people, in a fixed order.
  std::vector<std::string> warnings;
};

// Integer images become v / (2^bits - 1) in [0,1]; float images are returned unchanged.
// No colour transform is applied (height is data, even in an sRGB-tagged PNG). `info`, when
// given, receives the channel used and the input's warnings.
HeightField read_height_file(const std::string& path, const ReadOptions& options = {},
                             HeightInfo* info = nullptr);

// Same contract for an encoded image held in memory (an upload). `name_hint` carries the
// extension OIIO uses to pick a decoder when the content is ambiguous ("height.png").
HeightField read_height_memory(std::span<const std::byte> data, const std::string& name_hint,
                               const ReadOptions& options = {}, HeightInfo* info = nullptr);

// The warnings HeightInfo lists for a field (height_reader.cpp's rule, for any height field).
std::vector<std::string> height_warnings(const HeightField& field);

}  // namespace hbake::io
