#include "bake/planner.hpp"

#include <algorithm>

namespace hbake {

bool Plan::accumulates(Accumulator a) const {
  return std::find(accumulators.begin(), accumulators.end(), a) != accumulators.end();
}

Plan plan_bake(const BakeSpec& spec) {
  Plan p;
  std::vector<Accumulator> wanted;
  for (MapKind kind : spec.outputs) {
    const MapDescriptor& d = map_info(kind);
    for (Accumulator a : d.accumulators(spec)) wanted.push_back(a);
    p.normals = p.normals || d.needs_normals;
    p.horizon_map = p.horizon_map || d.source == MapSource::horizons;
    if (d.source == MapSource::surface) p.surface_maps.push_back(kind);
  }
  for (const AccumulatorInfo& a : accumulator_table())
    if (std::find(wanted.begin(), wanted.end(), a.id) != wanted.end())
      p.accumulators.push_back(a.id);
  p.horizon_integrate = !p.accumulators.empty();
  p.normals = p.normals || p.horizon_integrate;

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
  for (MapKind k : p.surface_maps) p.stages.push_back(map_name(k));
  if (p.normals) p.stages.push_back("finalize");
  p.stages.push_back("readback");
  return p;
}

}  // namespace hbake
