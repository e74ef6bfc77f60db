#include "bake/planner.hpp"

namespace hbake {

Plan plan_bake(const BakeSpec& spec) {
  Plan p;
  const bool bent = spec.wants(MapKind::bent_normal);
  p.accumulate_c = spec.wants(MapKind::shadowed_normal) ||
                   (bent && spec.bent_weighting == BentWeighting::cosine);
  p.accumulate_ao = spec.wants(MapKind::ao);
  p.accumulate_bent_uniform = bent && spec.bent_weighting == BentWeighting::uniform;
  p.accumulate_rnm = spec.wants(MapKind::rnm) && spec.rnm_shadowed;
  p.horizon_integrate =
      p.accumulate_c || p.accumulate_ao || p.accumulate_bent_uniform || p.accumulate_rnm;
  p.horizon_map = spec.wants(MapKind::horizon);
  // The classic rnm needs only the normals.
  p.normals = p.horizon_integrate || spec.wants(MapKind::normal) || spec.wants(MapKind::rnm);

  if (spec.horizon.algorithm == Algorithm::exact) {
    p.on_device = false;
    p.stages = {"reference"};
    return p;
  }
  p.stages.push_back("upload");
  p.stages.push_back("build");
  if (p.normals) p.stages.push_back("normals");
  if (p.horizon_integrate) p.stages.push_back("horizon_integrate");
  if (p.horizon_map) p.stages.push_back("horizon_map");
  if (p.normals) p.stages.push_back("finalize");
  p.stages.push_back("readback");
  return p;
}

}  // namespace hbake
