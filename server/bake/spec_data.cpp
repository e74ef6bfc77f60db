#include "bake/spec_data.hpp"

#include <algorithm>

namespace hbake {

bool SpecData::uses_scene_projection() const {
  return scene && wants(MapKind::shadowed_normal) && scene->has_ranges() &&
         !scene->whole_hemisphere();
}

bool SpecData::wants(MapKind kind) const {
  return std::find(outputs.begin(), outputs.end(), kind) != outputs.end();
}

}  // namespace hbake
