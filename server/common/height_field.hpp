// Plain data shared by every layer: a height map and a baked map image.
#pragma once

#include <cstddef>
#include <map>
#include <string>
#include <vector>

namespace hbake {

// Height samples at texel centres, row-major, row 0 at the top of the image.
// Integer images arrive normalised to [0,1]; float images as stored.
struct HeightField {
  int width = 0;
  int height = 0;
  std::vector<float> values;

  float at(int col, int row) const {
    return values[static_cast<std::size_t>(row) * static_cast<std::size_t>(width) +
                  static_cast<std::size_t>(col)];
  }
};

enum class Borders { wrap, clamp };

// One baked map: interleaved float pixels, row-major, row 0 at the top.
struct MapImage {
  std::string name;  // "normal", "ao", ...
  int width = 0;
  int height = 0;
  std::vector<std::string> channel_names;         // {"R","G","B"}, {"Y"}, ...
  std::vector<float> pixels;                      // width * height * channel_names.size()
  bool is_signed = false;                         // vector map: offset-encode for 16-bit PNG/TIFF
  std::map<std::string, std::string> attributes;  // written into the file header

  int channels() const { return static_cast<int>(channel_names.size()); }
};

}  // namespace hbake
