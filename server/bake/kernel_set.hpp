// Every device kernel the engine runs, with its host-side argument list as a type: `bind(args...)`
// sets all arguments in the order of the kernel's signature, so no argument index is kept in step
// with a .cl file by hand, and building one checks the compiled kernel's argument count against the
// type (a signature changed on one side only fails at build time, naming the kernel). The sources
// each kernel is composed from live here too, next to its signature.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "cl/devices.hpp"
#include "cl/kernel_source.hpp"
#include "common/error.hpp"
#include "shared/hbake_params.h"

namespace hbake::kernels {

using cl::Buffer;

template <class... Args>
class Typed {
 public:
  Typed() = default;
  explicit Typed(cl::Kernel kernel) : kernel_(std::move(kernel)) {
    if (kernel_.num_args() != sizeof...(Args))
      throw Error(ErrorCode::internal,
                  "kernel " + kernel_.name() + " takes " + std::to_string(kernel_.num_args()) +
                      " arguments; the host binds " + std::to_string(sizeof...(Args)));
  }
  bool valid() const { return kernel_.valid(); }
  // Sets every argument; returns the kernel for Device::launch.
  cl::Kernel& bind(const Args&... args) {
    unsigned index = 0;
    (kernel_.set_arg(index++, args), ...);
    return kernel_;
  }

 private:
  cl::Kernel kernel_;
};

// The normals, then the accumulators in accumulator-table order (maps.hpp: c, ao, bent_uniform,
// rnm, scene_c), then the scene bands — the tail every integration kernel shares (integrate.cl).
#define HB_ACCUMULATOR_ARGS Buffer, Buffer, Buffer, Buffer, Buffer, Buffer, Buffer, Buffer, Buffer

// layout.cl: grid, source columns, dense texel heights -> padded heights.
using PadHeights = Typed<HbGrid, Buffer, Buffer, Buffer>;
// layout.cl: grid, padded heights -> the map's column strips.
using ColumnStrips = Typed<HbGrid, Buffer, Buffer>;
// layout.cl: grid, source rows, padded heights -> the transposed frame's column strips.
using ColumnStripsTransposed = Typed<HbGrid, Buffer, Buffer, Buffer>;
// layout.cl: buffer, float count.
using ZeroFloats = Typed<Buffer, std::uint64_t>;
// normals.cl: grid, heights -> nx, ny, nz.
using Normals = Typed<HbGrid, Buffer, Buffer, Buffer, Buffer>;
// march_integrate.cl: grid, chunk, directions, heights, local search limits, normals +
// accumulators.
using MarchIntegrate = Typed<HbGrid, HbMarchChunk, Buffer, Buffer, Buffer, HB_ACCUMULATOR_ARGS>;
// integrate_slopes.cl: grid, chunk, directions, slope planes, normals + accumulators.
using IntegrateSlopes = Typed<HbGrid, HbMarchChunk, Buffer, Buffer, HB_ACCUMULATOR_ARGS>;
// horizon_march.cl: grid, chunk, directions, heights -> horizon map.
using MarchHorizonMap = Typed<HbGrid, HbMarchChunk, Buffer, Buffer, Buffer>;
// horizon_sweep.cl: walk frame, direction, chunk, slot layout, strips, hull stack -> slots.
using SweepHorizons =
    Typed<HbGrid, HbSweepDirection, HbSweepChunk, HbSlotLayout, Buffer, Buffer, Buffer>;
// sweep_integrate.cl: grid, chunk, slot layout, directions, slots, heights, normals + accumulators.
using SweepIntegrate =
    Typed<HbGrid, HbMarchChunk, HbSlotLayout, Buffer, Buffer, Buffer, HB_ACCUMULATOR_ARGS>;
// sweep_integrate.cl: grid, slot layout, direction, channel, channels, raw, slots, heights -> map.
using SweepHorizonMap =
    Typed<HbGrid, HbSlotLayout, HbSweepDirection, int, int, int, Buffer, Buffer, Buffer>;
// finalize.cl: grid, constants, rnm constants, normals + accumulators, then one output per
// finalize map in map-table order (normal, shadowed_normal, ao, bent_normal, rnm).
using Finalize = Typed<HbGrid, HbFinalize, HbRnmFinalize, HbSceneFinalize, HB_ACCUMULATOR_ARGS,
                       Buffer, Buffer, Buffer, Buffer, Buffer>;
// bounce.cl: grid, chunk, directions, heights, normals, constants, previous c and ao, albedo
// -> gathered sums.
using BounceGather = Typed<HbGrid, HbMarchChunk, Buffer, Buffer, Buffer, Buffer, Buffer, HbBounce,
                           Buffer, Buffer, Buffer, Buffer>;
// bounce.cl: grid, constants, normals, sums, base c and ao -> c and ao.
using BounceApply =
    Typed<HbGrid, HbBounce, Buffer, Buffer, Buffer, Buffer, Buffer, Buffer, Buffer, Buffer>;
// A surface map's kernel (maps.hpp SurfaceKernel): grid, heights, parameters -> map.
using Surface = Typed<HbGrid, Buffer, HbSurfaceParams, Buffer>;

#undef HB_ACCUMULATOR_ARGS

// Where each kernel's source comes from: the files composed in order, and the entry point.
struct Source {
  std::vector<std::string> files;
  std::string entry;
};

inline const Source kPadHeights{{"shared/hbake_params.h", "common.cl", "layout.cl"}, "pad_heights"};
inline const Source kColumnStrips{{"shared/hbake_params.h", "common.cl", "layout.cl"},
                                  "column_strips"};
inline const Source kColumnStripsTransposed{{"shared/hbake_params.h", "common.cl", "layout.cl"},
                                            "column_strips_transposed"};
inline const Source kZeroFloats{{"shared/hbake_params.h", "common.cl", "layout.cl"}, "zero_floats"};
inline const Source kNormals{{"shared/hbake_params.h", "common.cl", "normals.cl"},
                             "compute_normals"};
inline const Source kFinalize{{"shared/hbake_params.h", "common.cl", "finalize.cl"},
                              "finalize_maps"};
inline const Source kMarchIntegrate{{"shared/hbake_params.h", "common.cl", "integrate.cl",
                                     "horizon_march.cl", "march_integrate.cl"},
                                    "march_integrate"};
inline const Source kIntegrateSlopes{
    {"shared/hbake_params.h", "common.cl", "integrate.cl", "integrate_slopes.cl"},
    "integrate_slopes"};
inline const Source kMarchHorizonMap{{"shared/hbake_params.h", "common.cl", "horizon_march.cl"},
                                     "march_horizon_map"};
inline const Source kSweepHorizons{
    {"shared/hbake_params.h", "common.cl", "sweep_layout.cl", "horizon_sweep.cl"},
    "sweep_horizons"};
inline const Source kSweepIntegrate{
    {"shared/hbake_params.h", "common.cl", "integrate.cl", "sweep_layout.cl", "sweep_integrate.cl"},
    "sweep_integrate"};
inline const Source kSweepHorizonMap{
    {"shared/hbake_params.h", "common.cl", "integrate.cl", "sweep_layout.cl", "sweep_integrate.cl"},
    "sweep_horizon_map"};
inline const Source kBounceGather{
    {"shared/hbake_params.h", "common.cl", "integrate.cl", "horizon_march.cl", "bounce.cl"},
    "bounce_gather"};
inline const Source kBounceApply{
    {"shared/hbake_params.h", "common.cl", "integrate.cl", "horizon_march.cl", "bounce.cl"},
    "bounce_apply"};
inline Source surface_source(const char* file, const char* entry) {
  return {{"shared/hbake_params.h", "common.cl", file}, entry};
}

// Builds (through the program cache) and checks one kernel.
template <class K>
K build(cl::Device& device, const Source& source, const std::string& options) {
  std::vector<std::string_view> names;
  for (const auto& f : source.files) names.push_back(f);
  return K(device.kernel(cl::compose_source(names), options, source.entry));
}

}  // namespace hbake::kernels
