// The job preview (preview.png, spec `preview: true`): every baked map as a tile, side by side,
// and a lit render of the shadowed normal map (or of the normal map when the job has no
// shadowed normal) at a default light, through server/bake/render (the comparison report's
// code). Tiles are nearest-sampled down to at most kPreviewTile texels on the longer side.
#pragma once

#include <vector>

#include "bake/spec.hpp"
#include "common/height_field.hpp"

namespace hbake {

constexpr int kPreviewTile = 256;
// The default light: from the upper left of the image, 35 degrees above the surface.
constexpr double kPreviewElevationDeg = 35.0;
constexpr double kPreviewAzimuthDeg = 135.0;

// RGB in [0, 1]: vector maps as 0.5 v + 0.5, ao and rnm as stored, the horizon map's first
// channel as 0.5 s + 0.5, then the lit render (gray); tiles separated by 2 black columns.
// `maps` as the engine returns them (normal_y "-Y" flips y of vector maps: undone for the render).
MapImage make_preview(const std::vector<MapImage>& maps, const BakeSpec& spec);

// One map's tile of the preview, alone (GET /v1/jobs/{id}/previews/{map}.png): RGB in [0, 1],
// nearest-sampled to at most kPreviewTile on the longer side, coloured by the map table as above.
// `map.name` picks the map's encoding.
MapImage map_preview(const MapImage& map);

}  // namespace hbake
