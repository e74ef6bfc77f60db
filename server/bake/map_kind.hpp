// Which map: one value per row of the map table (maps.hpp), in the table's order. Its own header,
// so the spec's data (spec_data.hpp) can list outputs without the table.
#pragma once

namespace hbake {

enum class MapKind {
  normal,
  shadowed_normal,
  ao,
  bent_normal,
  horizon,
  rnm,
  curvature,
  shadow,
  cavity
};

}  // namespace hbake
