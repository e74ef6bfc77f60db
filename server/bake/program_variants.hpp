// Every OpenCL program the engine can build, with every set of build options it can pass: the
// one definition the engine's build calls use (program_options, sweep_program_options) and the
// list the strict compiles walk (scripts/strict-kernels.sh: clang as OpenCL C 1.2 and 3.0 on
// each, so a GPU driver's compiler sees nothing the suite has not compiled).
#pragma once

#include <string>
#include <vector>

#include "bake/kernel_set.hpp"

namespace hbake {

// Lane widths the engine accepts (EngineOptions::lanes; common.cl refuses any other).
inline constexpr int kLaneWidths[] = {1, 2, 4, 8, 16};
// EngineOptions::sweep_sampling values (kernels/sweep_layout.cl SWEEP_SAMPLING).
inline constexpr int kSweepSamplings[] = {0, 1, 2, 3};

bool valid_lanes(int lanes);
bool valid_sweep_sampling(int sampling);

// The kernels' build options: the lane width and the RNM basis (rnm_basis.hpp), the same for
// every bake on a device, so a new output set or map size never compiles anything; what a bake
// integrates and writes travels in HbGrid (accumulate, outputs), read from the map table.
std::string program_options(int lanes);
// The sweep's programs: the bake's options and how a texel takes its horizon from the lines.
std::string sweep_program_options(const std::string& options, int sampling);

struct ProgramVariant {
  const kernels::Source* source;  // the files composed and the entry point
  std::string options;            // without the -cl-std the program cache adds
};

// Every (kernel, options) pair the engine can build, over kLaneWidths and kSweepSamplings and the
// map table's surface kernels (lanes 1), in a fixed order.
std::vector<ProgramVariant> program_variants();

}  // namespace hbake
