#include "bake/preview.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "bake/render.hpp"

namespace hbake {

namespace {

constexpr int kGap = 2;

struct Tile {
  int width = 0, height = 0;
  std::vector<float> rgb;  // width * height * 3
};

// Nearest sampling of `channels`-channel pixels to at most kPreviewTile on the longer side;
// `to_rgb` maps one texel's channels to RGB.
template <class F>
Tile tile_of(const MapImage& m, F to_rgb) {
  const double scale =
      std::min(1.0, static_cast<double>(kPreviewTile) / std::max(m.width, m.height));
  Tile t;
  t.width = std::max(1, static_cast<int>(std::lround(m.width * scale)));
  t.height = std::max(1, static_cast<int>(std::lround(m.height * scale)));
  t.rgb.resize(static_cast<std::size_t>(t.width) * t.height * 3);
  for (int r = 0; r < t.height; ++r)
    for (int c = 0; c < t.width; ++c) {
      const int sr = std::min(m.height - 1, static_cast<int>((r + 0.5) * m.height / t.height));
      const int sc = std::min(m.width - 1, static_cast<int>((c + 0.5) * m.width / t.width));
      const std::size_t src = static_cast<std::size_t>(sr) * m.width + sc;
      const auto rgb = to_rgb(&m.pixels[src * m.channels()]);
      for (int a = 0; a < 3; ++a)
        t.rgb[(static_cast<std::size_t>(r) * t.width + c) * 3 + a] =
            std::clamp(static_cast<float>(rgb[a]), 0.0f, 1.0f);
    }
  return t;
}

}  // namespace

MapImage make_preview(const std::vector<MapImage>& maps, const BakeSpec& spec) {
  std::vector<Tile> tiles;
  const MapImage* lit_source = nullptr;
  for (const MapImage& m : maps) {
    if (m.name == "ao")
      tiles.push_back(tile_of(m, [](const float* p) { return std::array{p[0], p[0], p[0]}; }));
    else if (m.name == "rnm")
      tiles.push_back(tile_of(m, [](const float* p) { return std::array{p[0], p[1], p[2]}; }));
    else if (m.name == "horizon")
      tiles.push_back(tile_of(m, [](const float* p) {
        const float v = 0.5f * p[0] + 0.5f;
        return std::array{v, v, v};
      }));
    else if (m.channels() == 3)
      tiles.push_back(tile_of(m, [](const float* p) {
        return std::array{0.5f * p[0] + 0.5f, 0.5f * p[1] + 0.5f, 0.5f * p[2] + 0.5f};
      }));
    if (m.name == "shadowed_normal" || (m.name == "normal" && !lit_source)) lit_source = &m;
  }
  if (lit_source) {
    MapImage v = *lit_source;  // back to the +Y frame for the render
    if (spec.format.normal_y_down)
      for (std::size_t i = 0; i < v.pixels.size() / 3; ++i) v.pixels[3 * i + 1] *= -1.0f;
    render::MethodMaps mm;
    mm.normal = &v;
    mm.shadowed_normal = &v;
    const auto lit =
        render::shade(v.name == "shadowed_normal" ? render::Method::shadowed_normal
                                                  : render::Method::classic_normal,
                      mm,
                      render::light_direction(kPreviewElevationDeg * std::numbers::pi / 180,
                                              kPreviewAzimuthDeg * std::numbers::pi / 180));
    MapImage gray;
    gray.width = v.width;
    gray.height = v.height;
    gray.channel_names = {"Y"};
    gray.pixels = lit;
    tiles.push_back(tile_of(gray, [](const float* p) { return std::array{p[0], p[0], p[0]}; }));
  }
  MapImage out;
  out.name = "preview";
  out.channel_names = {"R", "G", "B"};
  for (const Tile& t : tiles) {
    out.width += t.width + (out.width > 0 ? kGap : 0);
    out.height = std::max(out.height, t.height);
  }
  out.width = std::max(out.width, 1);
  out.height = std::max(out.height, 1);
  out.pixels.assign(static_cast<std::size_t>(out.width) * out.height * 3, 0.0f);
  int x0 = 0;
  for (const Tile& t : tiles) {
    for (int r = 0; r < t.height; ++r)
      std::copy_n(&t.rgb[static_cast<std::size_t>(r) * t.width * 3], t.width * 3,
                  &out.pixels[(static_cast<std::size_t>(r) * out.width + x0) * 3]);
    x0 += t.width + kGap;
  }
  return out;
}

}  // namespace hbake
