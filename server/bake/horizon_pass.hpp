// One interface per horizon algorithm (spec horizon.algorithm): the march and the sweep run on
// the device behind HorizonPass; the exact one is the CPU reference. Each algorithm owns its
// build options, its buffer sizing, its chunk schedule and its cost-model coefficients
// (HorizonAlgorithm); the device bake (device_bake.hpp) owns the buffers every pass shares — the
// heights, the normals, the accumulators — and the stages around the pass.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "bake/engine_types.hpp"
#include "bake/horizon_algorithm.hpp"
#include "bake/plan.hpp"
#include "bake/spec.hpp"
#include "cl/devices.hpp"
#include "shared/hbake_params.h"

namespace hbake {

// What a pass works with: the bake's device, spec, plan, grid and shared buffers, and the
// bake's progress, cancel and allocation hooks.
struct PassContext {
  PassContext(cl::Device& d, const BakeSpec& s, const Plan& p, const EngineOptions& o)
      : device(d), spec(s), plan(p), options(o) {}

  cl::Device& device;
  const BakeSpec& spec;
  const Plan& plan;
  const EngineOptions& options;
  cl::DeviceInfo launch;  // the device as the launch policy sees it (work_groups.hpp launch_view)
  int lanes = 1;
  HbGrid grid{};                     // the map (h_max set at upload)
  std::vector<float> texel_heights;  // host copy, width x height, for layouts a pass builds
  cl::Buffer heights;                // padded rows (device_layout.hpp)
  cl::Buffer nx, ny, nz;             // planar normals
  std::vector<cl::Buffer> acc;       // accumulators, accumulator_table() order
  cl::Buffer scene_bands;            // HB_SCENE_BANDS HbSceneBand per direction (scene.hpp)
  std::function<cl::Buffer(std::size_t bytes)> create;  // counted allocation
  // Progress over the horizon work: `directions_done` of this stage's `stage` directions.
  std::function<void(double directions_done, const std::string& stage)> progress;
  const CancelToken* cancel = nullptr;
  int chunks = 0;  // launches enqueued by passes

  void check_cancel() const;
};

class HorizonPass {
 public:
  virtual ~HorizonPass() = default;
  // Builds the pass's kernels (program binaries cached per device) and its own layouts and
  // scratch for this map. `options`: the bake's build options (program_options).
  virtual void prepare(PassContext& ctx, const std::string& options) = 0;
  // Stage horizon_integrate: every integration direction phi_k = 2 pi (k + 1/2) / D, its slice
  // integrals added to ctx.acc, in chunks (progress, cancel between them).
  virtual void integrate(PassContext& ctx) = 0;
  // Stage horizon_map: `out` (texels x K floats, interleaved) gets sin(theta_h) toward
  // phi_j = 2 pi j / K, -1 where there is no sample — from the same horizons as integrate().
  virtual void horizon_map(PassContext& ctx, cl::Buffer& out, int azimuths) = 0;
  // Stage shadow: `out` (texels floats, dense rows) gets sin(theta_h) toward `azimuth` (radians,
  // counter-clockwise from +x), -1 where there is no sample: one fixed light's horizons.
  virtual void horizon_toward(PassContext& ctx, cl::Buffer& out, double azimuth) = 0;
};

// Launches `kernel` over a 2-D range of work-items (work_groups.hpp texel_launch: fixed groups on
// CPUs, dimension 0 rounded up; the kernel returns past the map's stride). lane_packed: each
// work-item covers LANES texels or lines.
cl::Event launch_texels(PassContext& ctx, cl::Kernel& kernel, std::array<std::size_t, 2> global,
                        bool lane_packed);

// Sets every float of `buffer` to zero on the device (layout.cl zero_floats: in parallel, where
// PoCL's fill runs on one thread), enqueued in order with the kernels.
void zero_buffer(PassContext& ctx, cl::Buffer& buffer);

// The march's direction table (phase: azimuths 2 pi (j + phase) / count) and chunk schedule
// (row bands x whole direction groups, two launches in flight, cancel checked before each),
// for every kernel that marches (march_pass.cpp; the bounce gather, device_bake.cpp).
// steps: samples per direction (0: the spec's horizon.steps); both calls of one pass agree.
cl::Buffer upload_march_directions(PassContext& ctx, int count, double phase, int steps = 0);
void run_march_chunks(PassContext& ctx, int directions, const std::string& stage,
                      const std::function<cl::Kernel&(const HbMarchChunk&)>& bind, int steps = 0);

std::unique_ptr<HorizonPass> make_march_pass();
std::unique_ptr<HorizonPass> make_sweep_pass();

// The sweep's walk frame (the map, or its transpose for shallow azimuths) in column strips
// (device_layout.hpp), laid out on the device from ctx.heights (layout.cl).
cl::Buffer sweep_strips(PassContext& ctx, const std::string& options, bool transposed);

// The sweep's horizon slopes tan(theta_h) at every texel for azimuths 2 pi (j + phase) / K into
// `out` (interleaved texels x K): the sweep's horizon map before the sine (engine_testing.hpp).
void sweep_slopes_into(PassContext& ctx, const std::string& options, cl::Buffer& out, int azimuths,
                       double phase);

// The exact algorithm: METHOD 6's reference (exact horizons, double precision) on the CPU.
BakeOutput bake_exact(const HeightField& field, const BakeSpec& spec, const Plan& plan,
                      const ProgressCallback& progress, const CancelToken* cancel,
                      const HeightField* albedo = nullptr);

}  // namespace hbake
