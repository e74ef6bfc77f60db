// hbaked as a user runs it: the one-shot bake writes every map and a manifest whose hashes
// match the files; bad input prints one clear line and exits non-zero.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "cl/devices.hpp"
#include "common/sha256.hpp"
#include "io/map_writer.hpp"
#include "png_input.hpp"

namespace fs = std::filesystem;

namespace {

struct Outcome {
  int status = -1;
  std::string output;  // stdout and stderr together
};

// `env`: assignments put before the command ("NAME=value ").
Outcome run(const std::string& args, const std::string& env = "") {
  const std::string cmd = env + std::string(HBAKE_HBAKED) + " " + args + " 2>&1";
  Outcome r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  while (std::size_t n = std::fread(buf.data(), 1, buf.size(), p)) r.output.append(buf.data(), n);
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

std::vector<std::byte> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::vector<char> c{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  std::vector<std::byte> out(c.size());
  std::memcpy(out.data(), c.data(), c.size());
  return out;
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("hbake-cli-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
  const std::string example_ = std::string(HBAKE_EXAMPLES) + "/rocks.png";
};

TEST_F(Cli, BakeWritesEveryMapAndAManifestThatHashesThem) {
  const Outcome r = run("bake " + example_ + " --spec " + HBAKE_EXAMPLES + "/rocks.json --out " +
                        dir_.string() + " --quality draft");
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(dir_ / "manifest.json");
  const auto manifest = nlohmann::json::parse(in);
  EXPECT_EQ(manifest["spec"]["quality"], "draft");
  EXPECT_EQ(manifest["spec"]["horizon"]["directions"], 16);
  EXPECT_EQ(manifest["input"]["width"], 256);
  ASSERT_EQ(manifest["outputs"].size(), 4u);
  for (const auto& o : manifest["outputs"]) {
    const auto bytes = read_bytes(dir_ / o["file"].get<std::string>());
    EXPECT_EQ(bytes.size(), o["bytes"].get<std::size_t>());
    EXPECT_EQ(hbake::sha256_hex(bytes), o["sha256"]) << o["file"];
  }
  std::vector<std::string> stages;
  for (const auto& s : manifest["stages"]) stages.push_back(s["name"]);
  EXPECT_NE(std::find(stages.begin(), stages.end(), "horizon_integrate"), stages.end());
  // The OpenCL implementation that baked it and its version, as the runtime reports them.
  const auto& device = manifest["device"];
  bool listed = false;
  for (const auto& d : hbake::cl::list_devices()) {
    if (d.id != device["id"]) continue;
    listed = true;
    EXPECT_EQ(device["platform"], d.platform);
    EXPECT_EQ(device["version"], d.version);
    EXPECT_EQ(device["driver_version"], d.driver_version);
  }
  EXPECT_TRUE(listed) << device.dump();
  // The EXR carries the normalised spec, so the bake can be reproduced from its output alone.
  const auto exr = hbake::io::decode_map(read_bytes(dir_ / "ao.exr"), "ao.exr");
  ASSERT_TRUE(exr.attributes.count("hbake:spec"));
  EXPECT_EQ(nlohmann::json::parse(exr.attributes.at("hbake:spec")), manifest["spec"]);
  // ... and where it came from; normal_y and the value encoding only where they mean something.
  EXPECT_EQ(exr.attributes.at("hbake:input"), "rocks.png");
  EXPECT_EQ(exr.attributes.at("hbake:input_sha256"), hbake::sha256_hex(read_bytes(example_)));
  EXPECT_EQ(exr.attributes.at("hbake:input_sha256"), manifest["input"]["sha256"]);
  EXPECT_EQ(exr.attributes.count("hbake:job"), 0u);  // a one-shot bake has no job
  EXPECT_EQ(exr.attributes.count("hbake:normal_y"), 0u);
  EXPECT_EQ(exr.attributes.count("hbake:encoding"), 0u);
  const auto normal = hbake::io::decode_map(read_bytes(dir_ / "normal.exr"), "normal.exr");
  EXPECT_EQ(normal.attributes.at("hbake:normal_y"), "+Y");
  EXPECT_EQ(normal.attributes.at("hbake:encoding"), "signed");
}

TEST_F(Cli, NormalOnlyBakeRunsNoHorizonStage) {
  const Outcome r = run("bake " + example_ + " --outputs normal -q --out " + dir_.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(r.output.empty()) << r.output;  // --quiet
  std::ifstream in(dir_ / "manifest.json");
  const auto manifest = nlohmann::json::parse(in);
  for (const auto& s : manifest["stages"]) EXPECT_NE(s["name"], "horizon_integrate");
  EXPECT_TRUE(fs::exists(dir_ / "normal.exr"));
  EXPECT_FALSE(fs::exists(dir_ / "ao.exr"));
}

TEST_F(Cli, PreviewAndRnmFlags) {
  const Outcome r =
      run("bake " + example_ + " --outputs normal,rnm --rnm-unshadowed --preview -q --out " +
          dir_.string());
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(dir_ / "manifest.json");
  const auto manifest = nlohmann::json::parse(in);
  EXPECT_EQ(manifest["spec"]["rnm"]["shadowed"], false);
  EXPECT_EQ(manifest["spec"]["preview"], true);
  ASSERT_EQ(manifest["outputs"].size(), 3u);  // normal, rnm, preview
  EXPECT_EQ(manifest["outputs"][2]["file"], "preview.png");
  const auto png = hbake::io::decode_map(read_bytes(dir_ / "preview.png"), "preview.png");
  EXPECT_EQ(png.width, 3 * 256 + 2 * 2);  // normal, rnm, lit normal map
  EXPECT_EQ(png.height, 256);
  // Classic rnm needs no horizons.
  for (const auto& s : manifest["stages"]) EXPECT_NE(s["name"], "horizon_integrate");
}

// `hbaked render`: max(0, L.c) of the baked file, whatever frame and format it was stored in.
TEST_F(Cli, RenderShadesTheBakedMapsInAnyFrameAndFormat) {
  const std::string plus = (dir_ / "plus").string(), minus = (dir_ / "minus").string();
  ASSERT_EQ(run("bake " + example_ +
                " --outputs shadowed_normal,normal,rnm -q --format float --out " + plus)
                .status,
            0);
  ASSERT_EQ(
      run("bake " + example_ +
          " --outputs shadowed_normal,normal,rnm -q --normal-y=-Y --file png16 --out " + minus)
          .status,
      0);
  const Outcome a = run("render " + plus + " --light 30,135 --out " + (dir_ / "a.exr").string());
  ASSERT_EQ(a.status, 0) << a.output;
  ASSERT_EQ(run("render " + minus + " --light 30,135 --out " + (dir_ / "b.exr").string()).status,
            0);
  const auto lit_a = hbake::io::decode_map(read_bytes(dir_ / "a.exr"), "a.exr");
  const auto lit_b = hbake::io::decode_map(read_bytes(dir_ / "b.exr"), "b.exr");
  const auto c = hbake::io::decode_map(read_bytes(dir_ / "plus" / "shadowed_normal.exr"), "c.exr");
  ASSERT_EQ(lit_a.channels(), 1);
  ASSERT_EQ(lit_a.width, 256);
  ASSERT_EQ(lit_b.pixels.size(), lit_a.pixels.size());
  const double deg = 3.14159265358979323846 / 180.0;
  const double l[3] = {std::cos(30 * deg) * std::cos(135 * deg),
                       std::cos(30 * deg) * std::sin(135 * deg), std::sin(30 * deg)};
  double worst_formula = 0, worst_frames = 0, lit_sum = 0;
  for (std::size_t i = 0; i < lit_a.pixels.size(); ++i) {
    const double expect = std::max(
        0.0, l[0] * c.pixels[3 * i] + l[1] * c.pixels[3 * i + 1] + l[2] * c.pixels[3 * i + 2]);
    worst_formula = std::max(worst_formula, std::abs(lit_a.pixels[i] - expect));
    worst_frames = std::max(worst_frames, std::abs(double(lit_a.pixels[i]) - lit_b.pixels[i]));
    lit_sum += lit_a.pixels[i];
  }
  EXPECT_LT(worst_formula, 1e-6);
  EXPECT_LT(worst_frames, 2e-4);  // the -Y PNG16's quantisation; a wrong y flip is ~0.5
  EXPECT_GT(lit_sum / static_cast<double>(lit_a.pixels.size()), 0.2);
  // The rnm render too: the -Y bake stores the mirrored basis's weights swapped.
  for (const char* d : {"plus", "minus"})
    ASSERT_EQ(run("render " + (dir_ / d).string() + " --light 30,135 --method rnm --out " +
                  (dir_ / (std::string(d) + "_rnm.exr")).string())
                  .status,
              0);
  const auto rnm_a = hbake::io::decode_map(read_bytes(dir_ / "plus_rnm.exr"), "a.exr");
  const auto rnm_b = hbake::io::decode_map(read_bytes(dir_ / "minus_rnm.exr"), "b.exr");
  double worst_rnm = 0;
  for (std::size_t i = 0; i < rnm_a.pixels.size(); ++i)
    worst_rnm = std::max(worst_rnm, std::abs(double(rnm_a.pixels[i]) - rnm_b.pixels[i]));
  EXPECT_LT(worst_rnm, 1e-3);
  // What the method needs and is not there, and a light outside the hemisphere.
  const Outcome missing = run("render " + plus + " --light 30,0 --method bent_normal --out " +
                              (dir_ / "x.exr").string());
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.output.find("no bent_normal map"), std::string::npos) << missing.output;
  EXPECT_EQ(run("render " + plus + " --light 95,0 --out " + (dir_ / "x.exr").string()).status, 2);
}

// A map whose bake the device cannot hold is refused from its header, at once and with the
// numbers, before its pixels are decoded (a 16384² bake once failed in clCreateBuffer after 73 s
// and 19 GB of RSS): here a 16384² horizon map, 32 floats a texel in one buffer.
TEST_F(Cli, AMapTooLargeForTheDeviceIsRefusedFromItsHeader) {
  fs::create_directories(dir_);
  const fs::path big = dir_ / "h16k.png";
  std::ofstream(big, std::ios::binary) << hbake::test::png16_header_only(16384);
  const auto t0 = std::chrono::steady_clock::now();
  const Outcome r = run("bake " + big.string() + " --outputs horizon --horizon-azimuths 32 --out " +
                        (dir_ / "out").string());
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("16384x16384 bake of these maps needs"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("in its largest buffer; device "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(" per buffer"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("decode"), std::string::npos) << "refused before decoding: " << r.output;
  EXPECT_LT(seconds, 30.0) << "no work before the refusal";
  EXPECT_FALSE(fs::exists(dir_ / "out" / "manifest.json"));
}

TEST_F(Cli, MissingInputIsOneClearLine) {
  const Outcome r = run("bake /nonexistent/height.png --out " + dir_.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.output.rfind("hbaked: error: ", 0), 0u) << r.output;
  EXPECT_NE(r.output.find("/nonexistent/height.png"), std::string::npos) << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "manifest.json"));
}

TEST_F(Cli, BadSpecValuesAreUsageErrorsNamingTheField) {
  Outcome r = run("bake " + example_ + " --borders mirror --out " + dir_.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("borders: 'mirror' is not one of wrap, clamp"), std::string::npos)
      << r.output;
  r = run("bake " + example_ + " --algorithm sweep --max-distance 0.25 --out " + dir_.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("horizon.max_distance: the sweep finds horizons at unlimited range"),
            std::string::npos)
      << r.output;
  r = run("bake " + example_ + " --outputs normal,glow --out " + dir_.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("outputs[1]"), std::string::npos) << r.output;
}

// The spec flags are the spec table's (server/spec/spec_flags.hpp): hbaked bake takes every one
// that means something without the service (not --priority, a queue's order).
TEST_F(Cli, BakeTakesTheSharedSpecFlags) {
  const Outcome r = run("bake " + example_ +
                        " --outputs horizon,bent_normal --quality custom --algorithm march"
                        " --directions 8 --steps 16 --max-distance 0.25 --horizon-azimuths 4"
                        " --bent-weighting uniform --format float --channel 0 --device cpu"
                        " -q --out " +
                        dir_.string());
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(dir_ / "manifest.json");
  const auto spec = nlohmann::json::parse(in)["spec"];
  EXPECT_EQ(spec["horizon"]["algorithm"], "march");
  EXPECT_EQ(spec["horizon"]["directions"], 8);
  EXPECT_EQ(spec["horizon"]["steps"], 16);
  EXPECT_EQ(spec["horizon"]["max_distance"], 0.25);
  EXPECT_EQ(spec["horizon"]["map_azimuths"], 4);
  EXPECT_EQ(spec["bent_normal"]["weighting"], "uniform");
  EXPECT_EQ(spec["format"]["type"], "float");
  EXPECT_EQ(spec["channel"], "0");
  EXPECT_EQ(spec["device"], "cpu");
  const Outcome queued = run("bake " + example_ + " --priority 70 -q --out " + dir_.string());
  EXPECT_EQ(queued.status, 2) << "a one-shot bake has no queue: " << queued.output;
  EXPECT_NE(queued.output.find("--priority"), std::string::npos) << queued.output;
}

TEST_F(Cli, UnreadableSpecFileIsAUsageError) {
  fs::create_directories(dir_);
  std::ofstream(dir_ / "bad.json") << "{not json";
  Outcome r = run("bake " + example_ + " --spec " + (dir_ / "bad.json").string() + " --out " +
                  (dir_ / "o").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(
      r.output.rfind(
          "hbaked: error: spec file '" + (dir_ / "bad.json").string() + "' is not valid JSON: ", 0),
      0u)
      << r.output;
  r = run("bake " + example_ + " --spec " + (dir_ / "missing.json").string() + " --out " +
          (dir_ / "o").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.output,
            "hbaked: error: cannot open spec file '" + (dir_ / "missing.json").string() + "'\n");
  EXPECT_FALSE(fs::exists(dir_ / "o" / "manifest.json"));
}

TEST_F(Cli, NotAnImageIsRejected) {
  fs::create_directories(dir_);
  std::ofstream(dir_ / "notes.png") << "this is not a png";
  const Outcome r =
      run("bake " + (dir_ / "notes.png").string() + " --out " + (dir_ / "o").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("notes.png"), std::string::npos) << r.output;
}

TEST_F(Cli, DevicesListsPocl) {
  const Outcome r = run("devices --json");
  ASSERT_EQ(r.status, 0) << r.output;
  const auto list = nlohmann::json::parse(r.output);
  ASSERT_FALSE(list.empty());
  bool cpu = false;
  for (const auto& d : list) cpu |= d["kind"] == "cpu";
  EXPECT_TRUE(cpu);
}

// --check bakes on each device and says whether it can, and if not why, with exit status 1: here
// PoCL with a device error injected at launch (cl/fault_injection.hpp).
TEST_F(Cli, DevicesCheckSaysWhichDeviceIsUsableAndWhyNot) {
  Outcome r = run("devices --check");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("pocl:0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("usable: baked 128x128 in "), std::string::npos) << r.output;
  r = run("devices --check --json", "HBAKE_INJECT_DEVICE_ERROR=pocl:0 ");
  EXPECT_EQ(r.status, 1) << r.output;
  const auto list = nlohmann::json::parse(r.output);
  ASSERT_FALSE(list.empty());
  EXPECT_EQ(list[0]["id"], "pocl:0");
  EXPECT_EQ(list[0]["check"]["usable"], false) << r.output;
  EXPECT_NE(list[0]["check"]["error"].get<std::string>().find(
                "device: clEnqueueNDRangeKernel: CL_OUT_OF_RESOURCES"),
            std::string::npos)
      << r.output;
}

}  // namespace
