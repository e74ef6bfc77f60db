// The per-device launch policy (bake/work_groups.hpp): lanes from the device's vector width,
// sweep work-groups that fill a GPU's SIMD and cover every line, fixed groups for the other
// launches on CPUs.
#include <gtest/gtest.h>

#include "bake/work_groups.hpp"

namespace hbake {
namespace {

cl::DeviceInfo device(const char* kind, int float_width = 1) {
  cl::DeviceInfo d;
  d.kind = kind;
  d.preferred_float_width = float_width;
  return d;
}

TEST(WorkGroups, LanesFollowTheVectorWidthOnCpusAndAreOneOnGpus) {
  EXPECT_EQ(default_lanes(device("cpu", 16)), 16);  // PoCL, AVX-512
  EXPECT_EQ(default_lanes(device("cpu", 8)), 8);    // AVX2
  EXPECT_EQ(default_lanes(device("cpu", 3)), 2);    // not a power of two: the one below
  EXPECT_EQ(default_lanes(device("cpu", 64)), 16);  // at most 16
  EXPECT_EQ(default_lanes(device("cpu", 0)), 1);
  EXPECT_EQ(default_lanes(device("gpu", 4)), 1);
  EXPECT_EQ(default_lanes(device("accelerator", 8)), 1);
}

TEST(WorkGroups, MarchChunksAreSmallOnCpusAndLargeOnGpus) {
  EXPECT_EQ(default_chunk_samples(device("cpu", 16)), 150'000'000);
  EXPECT_EQ(default_chunk_samples(device("gpu")), 4'000'000'000LL);
  EXPECT_EQ(default_chunk_samples(device("accelerator")), 150'000'000);
}

TEST(WorkGroups, TexelGroupsAreFixedOnCpusWhateverTheMapSize) {
  // Every width gets the same group, so PoCL compiles one work-group function per kernel; the
  // range is rounded up to whole groups, never down, and rows are not touched.
  for (std::size_t width : {1u, 5u, 48u, 80u, 1536u, 2048u, 2049u}) {
    const LaunchShape t = texel_launch(device("cpu", 16), {width, 7}, false);
    EXPECT_EQ(t.local[0], kCpuTexelGroup);
    EXPECT_EQ(t.local[1], 1u);
    EXPECT_EQ(t.global[0] % kCpuTexelGroup, 0u);
    EXPECT_GE(t.global[0], width);
    EXPECT_LT(t.global[0], width + kCpuTexelGroup);
    EXPECT_EQ(t.global[1], 7u);
    const LaunchShape l = texel_launch(device("cpu", 16), {width, 7}, true);
    EXPECT_EQ(l.local[0], kCpuLaneGroup);
    EXPECT_EQ(l.global[0] % kCpuLaneGroup, 0u);
    EXPECT_GE(l.global[0], width);
  }
  // GPUs: the exact range and the runtime's group.
  const LaunchShape g = texel_launch(device("gpu"), {1537, 9}, false);
  EXPECT_EQ(g.global, (std::array<std::size_t, 2>{1537, 9}));
  EXPECT_EQ(g.local, (std::array<std::size_t, 2>{0, 0}));
}

TEST(WorkGroups, SweepGroupsAreSingleItemsOnCpusAndWarpsOnGpus) {
  const LaunchShape cpu = sweep_launch(device("cpu", 16), 37, 8, 4096);
  EXPECT_EQ(cpu.global[0], 37u);
  EXPECT_EQ(cpu.local[0], 1u);
  // 1037 lines (no small divisor): whole warps, the global size rounded up to cover every line.
  const LaunchShape warp = sweep_launch(device("gpu"), 1037, 32, 1024);
  EXPECT_EQ(warp.local[0], 32u);
  EXPECT_EQ(warp.global[0], 1056u);
  EXPECT_EQ(warp.global[0] % warp.local[0], 0u);
  EXPECT_GE(warp.global[0], 1037u);
  EXPECT_EQ(warp.global[1], 1u);
  EXPECT_EQ(warp.local[1], 1u);
  // A kernel that cannot run a whole wavefront per group gets its largest group.
  const LaunchShape small = sweep_launch(device("gpu"), 100, 64, 48);
  EXPECT_EQ(small.local[0], 48u);
  EXPECT_EQ(small.global[0], 144u);
  cl::DeviceInfo gpu = device("gpu");
  gpu.max_allocation_bytes = std::uint64_t{20} << 30;
  EXPECT_EQ(sweep_scratch_bytes(gpu), std::size_t{256} << 20);
  gpu.max_allocation_bytes = std::uint64_t{256} << 20;  // the scratch (one buffer) still fits
  EXPECT_EQ(sweep_scratch_bytes(gpu), std::size_t{128} << 20);
  EXPECT_EQ(sweep_scratch_bytes(device("cpu")), kCpuSweepScratchBytes);
}

}  // namespace
}  // namespace hbake
