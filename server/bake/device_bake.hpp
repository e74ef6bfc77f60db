// One bake on a device: the buffers every horizon pass shares (heights, normals, the accumulators
// the plan asks for), the stages around the pass (upload, build, normals, surface maps,
// finalize, readback) and the progress and stage times of the whole. Memory is O(texels x
// outputs): horizons never outlive the chunk that computed them.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "bake/cost_model.hpp"
#include "bake/engine_types.hpp"
#include "bake/horizon_pass.hpp"
#include "bake/kernel_set.hpp"
#include "bake/scene.hpp"

namespace hbake {

class DeviceBake {
 public:
  DeviceBake(cl::Device& device, const EngineOptions& options, int lanes, const BakeSpec& spec,
             const Plan& plan, int width, int height, const ProgressCallback& progress,
             const CancelToken* cancel);
  // The context's hooks point into this object: it never moves.
  DeviceBake(const DeviceBake&) = delete;
  DeviceBake& operator=(const DeviceBake&) = delete;

  // Heights in texel units with guard columns, the shared planes; stage "upload".
  void upload_heights(const HeightField& field);
  // Given unit normals (interleaved x,y,z per texel) instead of heights: the planes only.
  void upload_normals(const std::vector<float>& normals);
  // Every kernel this plan needs, and only those; stage "build". from_slopes: the integration
  // reads given slope planes (integrate_from_slopes), no heights.
  void build(bool from_slopes = false);
  void normals();
  void surface_maps();
  void horizon_integrate();  // the pass's integrate(), stage "horizon_integrate"
  void horizon_map();
  // Stage shadow: each fixed light's visibility (the shadow map), from the pass's horizons.
  void light_shadows();  // the pass's horizon_map(), stage "horizon_map"
  // D planes of tan(theta_h) (dense width x height each), integrated in one launch.
  void integrate_from_slopes(const std::vector<float>& slopes, int directions);
  // Accumulated integrals -> the finalize maps (on the device); stage "finalize".
  void finalize(int directions);
  // METHOD 7: the plan's bounces of interreflection added to the finalized shadowed_normal (and
  // ao); stage "bounce". albedo: the job's albedo image (spec albedo "map"), else nullptr.
  void bounce(const HeightField* albedo);
  // The maps read back, in spec order.
  BakeOutput finish();

  PassContext& context() { return ctx_; }
  std::string options() const;  // the bake's build options (program_options)

 private:
  void report(double fraction, const std::string& stage);
  double progress_at(double directions_done, const std::string& stage) const;
  void end_stage(const std::string& name);
  void allocate_planes();
  std::array<std::size_t, 2> texel_range() const;

  PassContext ctx_;
  const ProgressCallback progress_;  // a copy: callers may pass a temporary
  std::unique_ptr<HorizonPass> pass_;
  std::size_t plane_ = 0, texels_ = 0;
  std::shared_ptr<std::atomic<std::int64_t>> live_ =
      std::make_shared<std::atomic<std::int64_t>>(0);  // device bytes held now
  std::uint64_t device_bytes_ = 0;                     // and the most held at once
  std::uint64_t largest_buffer_ = 0;                   // the largest single one
  int bounces_done_ = 0;                               // progress within stage "bounce"
  cl::Buffer horizon_;
  std::optional<SceneProjection> scene_;  // with a scene projection (plan: scene_c)
  kernels::Normals k_normals_;
  kernels::Finalize k_finalize_;
  kernels::IntegrateSlopes k_slopes_;
  kernels::BounceGather k_bounce_gather_;
  kernels::BounceApply k_bounce_apply_;
  std::vector<std::pair<MapKind, cl::Buffer>> outputs_;  // finalize.cl's, map-table order
  std::vector<kernels::Surface> k_surface_;              // plan.surface_maps order
  std::vector<MapImage> produced_;
  BakeOutput out_;
  using Clock = std::chrono::steady_clock;
  Clock::time_point stage_t0_ = Clock::now();
  const Clock::time_point bake_t0_ = Clock::now();
  const CostEstimate estimate_;  // for the ETA in progress reports
};

}  // namespace hbake
