// The cost model: the shape of its estimates (what grows with what) and the ETA blend. Its
// accuracy against measured bakes is checked in docs/accuracy.md (bench/accuracy.sh).
#include <gtest/gtest.h>

#include <algorithm>

#include "bake/cost_model.hpp"
#include "bake/device_fit.hpp"
#include "bake/planner.hpp"
#include "bake/spec.hpp"

namespace hbake {
namespace {

// A spec's cost, planned without a map's facts: what a bake of any such map costs at most.
CostEstimate estimate_cost(const BakeSpec& spec, int width, int height, int lanes = 16,
                           double device_speed = 1.0) {
  return hbake::estimate_cost(spec, plan_bake(spec), width, height, lanes, device_speed);
}

BakeSpec spec_with(const char* algorithm, int directions, int steps) {
  return parse_spec(
      {{"quality", "custom"},
       {"horizon", {{"algorithm", algorithm}, {"directions", directions}, {"steps", steps}}}});
}

// Host memory is a peak, not a sum: the upload layouts are freed before the maps come back, so
// an output set larger than the layouts adds exactly its bytes, and one smaller adds nothing.
// The process peak is the largest phase of device and host memory together, which is more than
// either side's peak and less than their sum (the sweep's buffers are gone before the maps come
// back); bench/run.sh compares it with peak RSS.
TEST(CostModel, HostMemoryHoldsTheHeightsThenTheMaps) {
  auto with_outputs = [](nlohmann::json outputs) {
    return parse_spec({{"quality", "production"}, {"outputs", std::move(outputs)}});
  };
  const std::uint64_t n = 1024ull * 1024, map3 = 3 * n * sizeof(float);
  const auto ao = estimate_cost(with_outputs({"ao"}), 1024, 1024);
  const auto ao_c = estimate_cost(with_outputs({"ao", "shadowed_normal"}), 1024, 1024);
  const auto all = estimate_cost(
      with_outputs({"ao", "shadowed_normal", "bent_normal", "normal", "horizon"}), 1024, 1024);
  const auto all_rnm = estimate_cost(
      with_outputs({"ao", "shadowed_normal", "bent_normal", "normal", "horizon", "rnm"}), 1024,
      1024);
  // The layouts are made on the device (layout.cl): before the maps the host holds the field and
  // the texel heights (4 MiB each) and the transposed frame's table of source rows only.
  const std::uint64_t field = n * sizeof(float);
  EXPECT_GE(ao.host_bytes, 2 * field);
  EXPECT_LT(ao.host_bytes, 2 * field + 65536);
  // ao and shadowed_normal read back (16 MiB) beside the field: above the heights.
  EXPECT_EQ(ao_c.host_bytes, field + 4 * n * sizeof(float));
  // Every map (18 channels, 72 MiB) is above them: one more 3-channel map adds its 12 MiB.
  EXPECT_EQ(all_rnm.host_bytes - all.host_bytes, map3);
  EXPECT_GE(all.process_bytes, std::max(all.device_bytes, all.host_bytes));
  EXPECT_LT(all.process_bytes, all.device_bytes + all.host_bytes);
  EXPECT_EQ(all.process_peak_bytes(), all.process_bytes + all.runtime_bytes);
  EXPECT_GT(all.runtime_bytes, 0u);
}

TEST(CostModel, TimeGrowsWithTheWorkAndTheSweepIgnoresSteps) {
  const auto a = estimate_cost(spec_with("march", 32, 64), 1024, 1024);
  const auto b = estimate_cost(spec_with("march", 32, 128), 1024, 1024);
  const auto c = estimate_cost(spec_with("march", 64, 64), 1024, 1024);
  EXPECT_GT(b.seconds, a.seconds);
  EXPECT_GT(c.seconds, a.seconds);
  EXPECT_NEAR(c.horizon_seconds, 2 * a.horizon_seconds, 1e-9);
  EXPECT_GT(estimate_cost(spec_with("march", 32, 64), 2048, 2048).seconds, 3.5 * a.seconds);
  const auto s1 = estimate_cost(spec_with("sweep", 32, 8), 1024, 1024);
  const auto s2 = estimate_cost(spec_with("sweep", 32, 256), 1024, 1024);
  EXPECT_DOUBLE_EQ(s1.seconds, s2.seconds);
  EXPECT_DOUBLE_EQ(estimate_cost(spec_with("sweep", 32, 8), 1024, 1024, 16, 2.0).seconds,
                   2.0 * s1.seconds);
}

// DESIGN principle 3, priced: memory grows with the outputs, never with the directions (the
// sweep holds a fixed batch of slot planes); only the 16-byte table entry per direction does,
// where the horizon phase is the peak.
TEST(CostModel, MemoryDoesNotGrowWithDirections) {
  for (const char* alg : {"march", "sweep"}) {
    const auto a = estimate_cost(spec_with(alg, 16, 64), 1024, 1024);
    const auto b = estimate_cost(spec_with(alg, 256, 64), 1024, 1024);
    EXPECT_GE(b.device_bytes, a.device_bytes) << alg;
    EXPECT_LE(b.device_bytes - a.device_bytes, 16u * (256 - 16)) << alg;
    EXPECT_GT(a.device_bytes, 1024u * 1024 * 4 * 7) << alg;  // heights, normals, accumulators
  }
  BakeSpec normal_only = spec_with("sweep", 32, 64);
  normal_only.outputs = {MapKind::normal};
  EXPECT_LT(estimate_cost(normal_only, 1024, 1024).device_bytes,
            estimate_cost(spec_with("sweep", 32, 64), 1024, 1024).device_bytes / 2);
}

TEST(CostModel, EtaMovesFromTheModelToTheMeasuredRate) {
  CostEstimate e;
  e.seconds = 10.0;
  EXPECT_DOUBLE_EQ(calibrated_eta(e, 0.0, 0.0), 10.0);
  // Half done in 2 s: the device is 2.5x faster than the model; past a quarter, trust it.
  EXPECT_DOUBLE_EQ(calibrated_eta(e, 2.0, 0.5), 2.0);
  const double early = calibrated_eta(e, 0.1, 0.05);  // 5 % in 0.1 s
  EXPECT_LT(early, 9.5);
  EXPECT_GT(early, 1.9);
  EXPECT_DOUBLE_EQ(calibrated_eta(e, 5.0, 1.0), 0.0);
}

}  // namespace
}  // namespace hbake

namespace hbake {
namespace {

// Whether a bake fits a device (device_fit.hpp): its peak against the device's memory, its
// largest buffer against the largest allocation; the message names both sides.
TEST(DeviceFit, ABakeOverEitherLimitIsRefusedWithBothNumbers) {
  BakeSpec spec;
  spec.outputs = {MapKind::normal, MapKind::shadowed_normal, MapKind::ao, MapKind::bent_normal};
  const CostEstimate e = estimate_cost(spec, plan_bake(spec), 8192, 8192);
  cl::DeviceInfo roomy;
  roomy.id = "gpu:0";
  roomy.global_memory_bytes = e.device_bytes;
  roomy.max_allocation_bytes = e.largest_buffer_bytes;
  EXPECT_EQ(device_fit_problem(e, roomy, 8192, 8192), "") << "exactly enough fits";

  cl::DeviceInfo small = roomy;
  small.global_memory_bytes = e.device_bytes - 1;
  const std::string total = device_fit_problem(e, small, 8192, 8192);
  EXPECT_NE(total.find("8192x8192"), std::string::npos) << total;
  EXPECT_NE(total.find("gpu:0"), std::string::npos) << total;
  EXPECT_NE(total.find(human_bytes(e.device_bytes)), std::string::npos) << total;
  EXPECT_NE(total.find(human_bytes(small.global_memory_bytes)), std::string::npos) << total;

  cl::DeviceInfo narrow = roomy;
  narrow.max_allocation_bytes = e.largest_buffer_bytes / 2;
  const std::string one = device_fit_problem(e, narrow, 8192, 8192);
  EXPECT_NE(one.find(human_bytes(e.largest_buffer_bytes) + " in its largest buffer"),
            std::string::npos)
      << one;
  EXPECT_NE(one.find("allows " + human_bytes(narrow.max_allocation_bytes) + " per buffer"),
            std::string::npos)
      << one;

  cl::DeviceInfo unknown;  // limits reported as 0: nothing to check against
  EXPECT_EQ(device_fit_problem(e, unknown, 8192, 8192), "");
}

TEST(DeviceFit, BytesReadAsAPersonWouldWriteThem) {
  EXPECT_EQ(human_bytes(12 * 1024), "12 KiB");
  EXPECT_EQ(human_bytes(std::uint64_t{512} << 20), "512 MiB");
  EXPECT_EQ(human_bytes(std::uint64_t{8} << 30), "8.0 GiB");
  EXPECT_EQ(human_bytes((std::uint64_t{43} << 29)), "21.5 GiB");
}

}  // namespace
}  // namespace hbake
