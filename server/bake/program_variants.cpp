#include "bake/program_variants.hpp"

#include <algorithm>
#include <deque>

#include "bake/maps.hpp"
#include "bake/rnm_basis.hpp"

namespace hbake {

bool valid_lanes(int lanes) {
  return std::find(std::begin(kLaneWidths), std::end(kLaneWidths), lanes) != std::end(kLaneWidths);
}

bool valid_sweep_sampling(int sampling) {
  return std::find(std::begin(kSweepSamplings), std::end(kSweepSamplings), sampling) !=
         std::end(kSweepSamplings);
}

std::string program_options(int lanes) {
  return "-DLANES=" + std::to_string(lanes) + rnm_basis_options();
}

std::string sweep_program_options(const std::string& options, int sampling) {
  return options + " -DSWEEP_SAMPLING=" + std::to_string(sampling);
}

std::vector<ProgramVariant> program_variants() {
  using namespace kernels;
  // Built with the bake's options (device_bake.cpp, march_pass.cpp, sweep_pass.cpp's strips).
  static const Source* const plain[] = {
      &kPadHeights, &kColumnStrips,   &kColumnStripsTransposed, &kZeroFloats,      &kNormals,
      &kFinalize,   &kMarchIntegrate, &kIntegrateSlopes,        &kMarchHorizonMap, &kBounceGather,
      &kBounceApply};
  // Built with sweep_program_options (sweep_pass.cpp).
  static const Source* const sweep[] = {&kSweepHorizons, &kSweepIntegrate, &kSweepHorizonMap};
  // Surface maps' kernels from the map table, built at lanes 1 (device_bake.cpp).
  static const std::deque<Source> surface = [] {
    std::deque<Source> out;
    for (const MapDescriptor& m : map_table())
      if (m.surface) out.push_back(surface_source(m.surface->file, m.surface->entry));
    return out;
  }();
  std::vector<ProgramVariant> out;
  for (int lanes : kLaneWidths) {
    const std::string options = program_options(lanes);
    for (const Source* s : plain) out.push_back({s, options});
    for (int sampling : kSweepSamplings)
      for (const Source* s : sweep) out.push_back({s, sweep_program_options(options, sampling)});
  }
  for (const Source& s : surface) out.push_back({&s, program_options(1)});
  return out;
}

}  // namespace hbake
