#include "bake/preview.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "bake/maps.hpp"
#include "bake/render.hpp"

namespace hbake {

namespace {

constexpr int kGap = 2;

struct Tile {
  int width = 0, height = 0;
  std::vector<float> rgb;  // width * height * 3
};

// Nearest sampling to at most kPreviewTile on the longer side; each texel's colour is the map
// table's (maps.hpp preview_rgb: the map's encoding decides).
Tile tile_of(const MapImage& m, MapEncoding encoding) {
  const double scale =
      std::min(1.0, static_cast<double>(kPreviewTile) / std::max(m.width, m.height));
  const double value_scale = max_abs_value(m);
  Tile t;
  t.width = std::max(1, static_cast<int>(std::lround(m.width * scale)));
  t.height = std::max(1, static_cast<int>(std::lround(m.height * scale)));
  t.rgb.resize(static_cast<std::size_t>(t.width) * t.height * 3);
  for (int r = 0; r < t.height; ++r)
    for (int c = 0; c < t.width; ++c) {
      const int sr = std::min(m.height - 1, static_cast<int>((r + 0.5) * m.height / t.height));
      const int sc = std::min(m.width - 1, static_cast<int>((c + 0.5) * m.width / t.width));
      const std::size_t src = static_cast<std::size_t>(sr) * m.width + sc;
      preview_rgb(encoding, &m.pixels[src * m.channels()], m.channels(), value_scale,
                  &t.rgb[(static_cast<std::size_t>(r) * t.width + c) * 3]);
    }
  return t;
}

}  // namespace

MapImage map_preview(const MapImage& map) {
  const MapDescriptor* d = find_map(map.name);
  const Tile t = tile_of(map, d ? d->encoding : MapEncoding::unit);
  MapImage out;
  out.name = map.name + "-preview";
  out.width = t.width;
  out.height = t.height;
  out.channel_names = {"R", "G", "B"};
  out.pixels = t.rgb;
  return out;
}

MapImage make_preview(const std::vector<MapImage>& maps, const BakeSpec& spec) {
  std::vector<Tile> tiles;
  const MapImage* lit_source = nullptr;
  for (const MapImage& m : maps) {
    if (const MapDescriptor* d = find_map(m.name)) tiles.push_back(tile_of(m, d->encoding));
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
    tiles.push_back(tile_of(gray, MapEncoding::unit));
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
