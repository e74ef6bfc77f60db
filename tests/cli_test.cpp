// hbaked as a user runs it: the one-shot bake writes every map and a manifest whose hashes
// match the files; bad input prints one clear line and exits non-zero.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "common/sha256.hpp"
#include "io/map_writer.hpp"

namespace fs = std::filesystem;

namespace {

struct Outcome {
  int status = -1;
  std::string output;  // stdout and stderr together
};

Outcome run(const std::string& args) {
  const std::string cmd = std::string(HBAKE_HBAKED) + " " + args + " 2>&1";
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
  // The EXR carries the normalised spec, so the bake can be reproduced from its output alone.
  const auto exr = hbake::io::decode_map(read_bytes(dir_ / "ao.exr"), "ao.exr");
  ASSERT_TRUE(exr.attributes.count("hbake:spec"));
  EXPECT_EQ(nlohmann::json::parse(exr.attributes.at("hbake:spec")), manifest["spec"]);
  EXPECT_EQ(exr.attributes.at("hbake:normal_y"), "+Y");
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

// The spec flags are the client's (client/spec_flags.hpp): hbaked bake takes every one of them.
TEST_F(Cli, BakeTakesTheSharedSpecFlags) {
  const Outcome r = run("bake " + example_ +
                        " --outputs horizon,bent_normal --quality custom --algorithm march"
                        " --directions 8 --steps 16 --max-distance 0.25 --horizon-azimuths 4"
                        " --bent-weighting uniform --format float --channel 0 --device cpu"
                        " --priority 70 -q --out " +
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
  EXPECT_EQ(spec["priority"], 70);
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

}  // namespace
