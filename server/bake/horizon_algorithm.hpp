// What each horizon algorithm (spec horizon.algorithm) tells the rest of the engine without a
// device: its cost-model coefficients, its buffer sizes, and how to make its device pass
// (horizon_pass.hpp). The cost model reads it as plain arithmetic; nothing here is OpenCL.
#pragma once

#include <cstdint>
#include <memory>

#include "bake/plan.hpp"
#include "bake/spec.hpp"

namespace hbake {

class HorizonPass;

struct HorizonAlgorithm {
  Algorithm id;
  // Cost model: seconds per texel x direction on the reference machine (PoCL, 2 cores), fitted to
  // bench/accuracy.sh (docs/accuracy.md "Cost model").
  double (*seconds_per_texel_direction)(const BakeSpec& spec, int width, int height);
  // The pass's own device buffers (layouts, scratch, tables) beyond the shared ones.
  std::uint64_t (*device_bytes)(const BakeSpec& spec, const Plan& plan, int width, int height,
                                int lanes);
  // The pass's own device buffers while it writes the horizon map or a light's horizons (after
  // the integration: the sweep keeps one direction's slot planes then, not the batch).
  std::uint64_t (*map_device_bytes)(const BakeSpec& spec, const Plan& plan, int width, int height,
                                    int lanes);
  // The largest single device buffer the pass allocates (a device refuses one over
  // CL_DEVICE_MAX_MEM_ALLOC_SIZE, whatever its total memory).
  std::uint64_t (*largest_buffer)(const BakeSpec& spec, const Plan& plan, int width, int height,
                                  int lanes);
  // The most host memory the pass holds at once while it builds what it uploads (layouts,
  // tables; freed once uploaded, so it never coexists with the maps read back).
  std::uint64_t (*host_bytes)(const BakeSpec& spec, const Plan& plan, int width, int height,
                              int lanes);
  // The device pass; nullptr for the CPU reference.
  std::unique_ptr<HorizonPass> (*make_pass)();
};

const HorizonAlgorithm& horizon_algorithm(Algorithm a);
// Each algorithm's entry, defined beside its pass (march_pass.cpp, sweep_pass.cpp, exact_bake.cpp).
const HorizonAlgorithm& march_algorithm();
const HorizonAlgorithm& sweep_algorithm();
const HorizonAlgorithm& exact_algorithm();

}  // namespace hbake
