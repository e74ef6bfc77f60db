// Time and memory of a bake before it runs (DESIGN principle 5: every knob has a price tag).
// The coefficients are fitted to the measured grid of docs/accuracy.md (bench/accuracy.sh) on
// the reference machine (PoCL, 2 cores, AVX-512); a device that runs faster or slower scales
// the time by one factor, which the service can learn from a job's first seconds
// (calibrated_eta). Memory follows from the engine's buffer sizes and does not depend on the
// device.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "bake/plan.hpp"
#include "bake/spec.hpp"

namespace hbake {

struct CostEstimate {
  double seconds = 0.0;            // whole bake on the reference machine, times device_speed
  double horizon_seconds = 0.0;    // the horizon + integration stages alone
  std::uint64_t device_bytes = 0;  // device buffers held at once, at the peak
  // The largest single device buffer (a device allows at most CL_DEVICE_MAX_MEM_ALLOC_SIZE in
  // one, whatever its total memory).
  std::uint64_t largest_buffer_bytes = 0;
  std::uint64_t host_bytes = 0;  // host memory at its peak (heights, then layouts or outputs)
  // Device and host memory together at the bake's largest phase (on a CPU device the buffers
  // live in host memory too): not their sum, since the peaks fall in different phases.
  std::uint64_t process_bytes = 0;
  // The OpenCL runtime's own memory in a process that bakes (reference machine), once per
  // process however many bakes it runs.
  std::uint64_t runtime_bytes = 0;
  // A process that runs this one bake at a time, at its peak (bench/run.sh measures it against
  // peak RSS).
  std::uint64_t process_peak_bytes() const { return process_bytes + runtime_bytes; }
};

// Estimate for baking a width x height map with `spec` (validated) as `plan` runs it (one made
// with the map's SurfaceFacts may skip stages; planner.hpp has the overload that plans first),
// `lanes` texels per work-item on the device (affects padding only). device_speed: seconds on
// this device per second on the reference machine (1 = reference).
CostEstimate estimate_cost(const BakeSpec& spec, const Plan& plan, int width, int height,
                           int lanes = 16, double device_speed = 1.0);

// The estimate stage by stage (reference machine): each of plan.stages with its seconds and the
// device memory it adds; the seconds sum to estimate_cost's.
struct StageCost {
  std::string name;
  double seconds = 0.0;
  std::uint64_t bytes = 0;
};
std::vector<StageCost> stage_costs(const BakeSpec& spec, const Plan& plan, int width, int height,
                                   int lanes = 16);

// Remaining seconds once a fraction of the bake is done after `elapsed` seconds: the model's
// estimate rescaled by what the device has shown so far (blended toward the measured rate as
// the fraction grows, so an early, noisy fraction does not swing it).
double calibrated_eta(const CostEstimate& estimate, double elapsed, double fraction);

}  // namespace hbake
