// How a height map's channel is chosen and checked (height_reader.cpp's part that knows about
// channels): the spec's `channel` against an image's channels, the check that makes `auto` safe
// on colour images, and the warnings of a decoded field. Internal to server/io.
#pragma once

#include <OpenImageIO/imageio.h>

#include <cstddef>
#include <string>

namespace hbake::io::detail {

enum class Pick {
  single,     // one channel as stored
  luminance,  // Rec. 709 luminance of channels 0-2
  agreeing,   // "auto" on 2-4 channels: channel 0, once the others are shown to add nothing
};

struct ChannelChoice {
  Pick pick = Pick::single;
  int channel = 0;  // for Pick::single
};

// ReadOptions::channel against the image's channels; Error(unsupported_image) naming `name`
// for a channel it lacks.
ChannelChoice choose_channel(const OIIO::ImageSpec& s, const std::string& want,
                             const std::string& name);

// The spec's name for channel c of the image: its name where the spec has it, else its index.
std::string channel_label(const OIIO::ImageSpec& s, int c);

// Channel "auto" on 2-4 channels: what would make channel 0 the wrong height. The colour
// channels (R, G, B: the first three, or the first alone beside an alpha) must be equal at every
// texel and the alpha (the 2nd of two channels, the 4th of four) constant; otherwise
// Error(invalid_spec, field "channel") naming the texel and the choices.
class AgreementCheck {
 public:
  AgreementCheck(const OIIO::ImageSpec& s, std::string name);
  // `v`: `count` interleaved texels of every channel, starting at texel `first`.
  void check(const float* v, std::size_t count, std::size_t first);

 private:
  std::string texel(std::size_t i) const;
  std::string names(int from, int to) const;
  [[noreturn]] void refuse_colour(const float* px, std::size_t i) const;
  [[noreturn]] void refuse_alpha(float a, std::size_t i) const;

  const OIIO::ImageSpec& spec_;
  int n_, colour_, alpha_;
  std::string name_;
  bool have_alpha_ = false;
  float alpha0_ = 0.0f;
};

}  // namespace hbake::io::detail
