// The spec flags `hbake submit` and `hbaked bake` share (server/spec/spec_flags.hpp, built from
// the spec field table): list splitting, each flag's field, the spec file underneath, both
// binaries offering exactly these flags (less --priority on a bake without the service), their
// help, and the READMEs' flag lists.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "spec/spec_flags.hpp"

namespace {

namespace fs = std::filesystem;
using hbake::cli::SpecFlags;
using nlohmann::json;

// Parses `args` with the spec flags alone and returns the spec they lay over `base`.
json spec_for(const std::string& args, json base = json::object()) {
  CLI::App app{"test"};
  SpecFlags flags;
  hbake::cli::add_spec_flags(app, flags);
  app.parse(args, false);
  return hbake::cli::apply_spec_flags(std::move(base), flags);
}

TEST(SplitList, TrimsItemsAndDropsEmptyOnes) {
  using V = std::vector<std::string>;
  EXPECT_EQ(hbake::cli::split_list("normal,ao"), (V{"normal", "ao"}));
  EXPECT_EQ(hbake::cli::split_list(" normal , ao,,\tshadowed_normal ,"),
            (V{"normal", "ao", "shadowed_normal"}));
  EXPECT_EQ(hbake::cli::split_list("pocl:0"), (V{"pocl:0"}));
  EXPECT_EQ(hbake::cli::split_list(""), V{});
  EXPECT_EQ(hbake::cli::split_list(" , ,"), V{});
}

TEST(SpecFlags, EveryFlagSetsItsField) {
  const json spec = spec_for(
      "--outputs normal,ao --depth 0.08 --borders clamp --quality custom --algorithm march"
      " --directions 24 --steps 48 --max-distance 0.25 --horizon-azimuths 16 --normal-y -Y"
      " --format float --file png16 --bent-weighting uniform --curvature-radius 3"
      " --rnm-unshadowed --preview"
      " --channel R --device cpu --priority 80");
  EXPECT_EQ(spec, json({{"outputs", {"normal", "ao"}},
                        {"depth", 0.08},
                        {"borders", "clamp"},
                        {"quality", "custom"},
                        {"horizon",
                         {{"algorithm", "march"},
                          {"directions", 24},
                          {"steps", 48},
                          {"max_distance", 0.25},
                          {"map_azimuths", 16}}},
                        {"format", {{"normal_y", "-Y"}, {"type", "float"}, {"file", "png16"}}},
                        {"bent_normal", {{"weighting", "uniform"}}},
                        {"curvature", {{"radius", 3}}},
                        {"rnm", {{"shadowed", false}}},
                        {"preview", true},
                        {"channel", "R"},
                        {"device", "cpu"},
                        {"priority", 80}}));
}

// --scene FILE puts the file's object under "scene" as it is (the server validates it); a file
// that is not a JSON object is an error naming the scene file.
TEST(SpecFlags, SceneFileBecomesTheSpecsScene) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("hbake-scene-flag-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const json scene = {{"lights", {{{"type", "directional"}, {"elevation", {25, 70}}}}}};
  std::ofstream((dir / "scene.json").string()) << scene.dump();
  std::ofstream((dir / "bad.json").string()) << "[1, 2]";
  EXPECT_EQ(spec_for("--scene " + (dir / "scene.json").string())["scene"], scene);
  try {
    spec_for("--scene " + (dir / "bad.json").string());
    ADD_FAILURE() << "no error for a scene file holding an array";
  } catch (const hbake::cli::SpecFileError& e) {
    EXPECT_NE(std::string(e.what()).find("scene file"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

// --albedo FILE is an input beside the height map, not a spec field: the spec is unchanged and
// the path is kept for the caller (hbaked reads it, hbake uploads it as part 'albedo').
TEST(SpecFlags, AlbedoIsAnInputNotASpecField) {
  CLI::App app{"test"};
  SpecFlags flags;
  hbake::cli::add_spec_flags(app, flags);
  app.parse("--albedo stone_albedo.png --depth 0.1", false);
  ASSERT_TRUE(flags.albedo_file.has_value());
  EXPECT_EQ(*flags.albedo_file, "stone_albedo.png");
  EXPECT_EQ(hbake::cli::apply_spec_flags(json::object(), flags), (json{{"depth", 0.1}}));
}

TEST(SpecFlags, FlagsOverrideTheBaseAndKeepTheRest) {
  const json base = {{"outputs", {"normal"}}, {"depth", 0.08},
                     {"borders", "wrap"},     {"horizon", {{"steps", 64}}},
                     {"format", "half"},  // not an object: a flag's nested field replaces it
                     {"preview", false}};
  const json spec = spec_for(
      "--outputs ao,shadowed_normal --depth 0.1 --directions 16"
      " --normal-y -Y --priority 0",
      base);
  EXPECT_EQ(spec, json({{"outputs", {"ao", "shadowed_normal"}},
                        {"depth", 0.1},
                        {"borders", "wrap"},
                        {"horizon", {{"steps", 64}, {"directions", 16}}},
                        {"format", {{"normal_y", "-Y"}}},
                        {"preview", false},
                        {"priority", 0}}));
  // Nothing given: the base as it was (a zero or false default is not "given").
  EXPECT_EQ(spec_for("", base), base);
  EXPECT_EQ(spec_for(""), json::object());
}

TEST(SpecFlags, BadValueTypesAreParseErrors) {
  EXPECT_THROW(spec_for("--depth deep"), CLI::ParseError);
  EXPECT_THROW(spec_for("--directions many"), CLI::ParseError);
  EXPECT_THROW(spec_for("--colour red"), CLI::ParseError);
}

class SpecFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("hbake-spec-flags-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return (dir_ / name).string();
  }
  fs::path dir_;
};

TEST_F(SpecFile, IsTheBaseTheFlagsOverride) {
  SpecFlags flags;
  flags.spec_file = write("spec.json", R"({"quality": "draft", "depth": 0.2})");
  flags.given["depth"] = 0.1;
  EXPECT_EQ(hbake::cli::spec_from_flags(flags), json({{"quality", "draft"}, {"depth", 0.1}}));
  EXPECT_EQ(hbake::cli::spec_from_flags(SpecFlags{}), json::object());
}

TEST_F(SpecFile, UnreadableNotJsonOrNotAnObjectIsAnErrorNamingTheFile) {
  auto message = [](const std::string& path) {
    try {
      hbake::cli::read_spec_file(path);
    } catch (const hbake::cli::SpecFileError& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  const std::string missing = (dir_ / "missing.json").string();
  EXPECT_EQ(message(missing), "cannot open spec file '" + missing + "'");
  const std::string bad = write("bad.json", "{not json");
  EXPECT_EQ(message(bad).rfind("spec file '" + bad + "' is not valid JSON: ", 0), 0u)
      << message(bad);
  const std::string list = write("list.json", "[1, 2]");
  EXPECT_EQ(message(list), "spec file '" + list + "' must hold a JSON object");
}

// --- both binaries -------------------------------------------------------------------------

std::string run_stdout(const std::string& command) {
  std::string out;
  FILE* p = ::popen((command + " 2>/dev/null").c_str(), "r");
  if (p == nullptr) return out;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
  ::pclose(p);
  return out;
}

// The long option names a CLI11 help text lists ("  -o,--out TEXT REQUIRED  ..." -> "--out").
std::set<std::string> help_options(const std::string& help) {
  std::set<std::string> names;
  static const std::regex option(R"(^\s+(?:-\w,)?(--[a-z][a-z0-9-]*))");
  std::istringstream lines(help);
  for (std::string line; std::getline(lines, line);) {
    std::smatch m;
    if (std::regex_search(line, m, option)) names.insert(m[1]);
  }
  return names;
}

std::set<std::string> library_flags() {
  CLI::App app{"test"};
  SpecFlags flags;
  hbake::cli::add_spec_flags(app, flags);
  std::set<std::string> names;
  for (const CLI::Option* o : app.get_options())
    for (const auto& n : o->get_lnames())
      if (n != "help") names.insert("--" + n);
  return names;
}

std::set<std::string> minus(std::set<std::string> a, const std::set<std::string>& b) {
  for (const auto& x : b) a.erase(x);
  return a;
}

TEST(SpecFlagsBinaries, BothCommandsOfferExactlyTheSharedSpecFlags) {
  const std::set<std::string> spec = library_flags();
  EXPECT_EQ(spec, (std::set<std::string>{"--spec",
                                         "--outputs",
                                         "--depth",
                                         "--borders",
                                         "--quality",
                                         "--algorithm",
                                         "--directions",
                                         "--steps",
                                         "--max-distance",
                                         "--horizon-azimuths",
                                         "--normal-y",
                                         "--format",
                                         "--file",
                                         "--bent-weighting",
                                         "--curvature-radius",
                                         "--cavity-radius",
                                         "--rnm-unshadowed",
                                         "--preview",
                                         "--channel",
                                         "--device",
                                         "--priority",
                                         "--scene",
                                         "--albedo"}));
  const auto bake = help_options(run_stdout(std::string(HBAKE_HBAKED) + " bake --help"));
  const auto plan = help_options(run_stdout(std::string(HBAKE_HBAKED) + " plan --help"));
  const auto submit = help_options(run_stdout(std::string(HBAKE_CLIENT_BIN) + " submit --help"));
  for (const auto& flag : spec) {
    EXPECT_TRUE(submit.count(flag)) << "hbake submit lacks " << flag;
    // A bake on this machine has no queue: --priority would do nothing there.
    if (flag == "--priority") {
      EXPECT_FALSE(bake.count(flag)) << "hbaked bake offers " << flag;
      EXPECT_FALSE(plan.count(flag)) << "hbaked plan offers " << flag;
      continue;
    }
    EXPECT_TRUE(bake.count(flag)) << "hbaked bake lacks " << flag;
    EXPECT_TRUE(plan.count(flag)) << "hbaked plan lacks " << flag;
  }
  // Whatever else each command offers is its own, never a spec field.
  EXPECT_EQ(minus(bake, spec), (std::set<std::string>{"--help", "--out", "--lanes", "--quiet"}));
  EXPECT_EQ(minus(plan, spec), (std::set<std::string>{"--help"}));
  EXPECT_EQ(minus(submit, spec),
            (std::set<std::string>{"--help", "--idempotency-key", "--notify", "--wait", "--out",
                                   "--jobs", "--keep-running"}));
}

// Help for the people who bake: --outputs names every map and the default, every default and
// choice comes from the field table, and no page points into the developers' documents.
TEST(SpecFlagsBinaries, HelpNamesTheMapsAndDefaultsAndNoInternalSections) {
  const std::string submit = run_stdout(std::string(HBAKE_CLIENT_BIN) + " submit --help");
  const std::string bake = run_stdout(std::string(HBAKE_HBAKED) + " bake --help");
  for (const std::string* help : {&submit, &bake}) {
    const std::string outputs = help->substr(help->find("--outputs"));
    const std::string line = outputs.substr(0, outputs.find('\n'));
    for (const auto& map : hbake::spec::field("outputs").choices)
      EXPECT_NE(line.find(map), std::string::npos) << map << " missing from: " << line;
    EXPECT_NE(line.find("default shadowed_normal,ao,normal"), std::string::npos) << line;
    EXPECT_NE(help->find("--borders wrap|clamp"), std::string::npos);
    EXPECT_NE(help->find("(default wrap)"), std::string::npos);
    EXPECT_NE(help->find("(4-4096; default set by --quality: 32 in production)"),
              std::string::npos);
    EXPECT_NE(help->find("(1-16; default 1)"), std::string::npos);  // --curvature-radius
  }
  std::vector<std::string> pages;
  for (const char* c : {"", " bake", " plan", " serve", " render", " devices", " token", " store"})
    pages.push_back(run_stdout(std::string(HBAKE_HBAKED) + c + " --help"));
  for (const char* c :
       {"", " submit", " status", " watch", " fetch", " cancel", " list", " devices"})
    pages.push_back(run_stdout(std::string(HBAKE_CLIENT_BIN) + c + " --help"));
  static const std::regex internal(R"(METHOD \d|README|docs/|spec_fields|\.md\b)");
  for (const auto& page : pages) {
    EXPECT_GT(page.size(), 40u);
    std::smatch m;
    EXPECT_FALSE(std::regex_search(page, m, internal)) << m.str() << " in:\n" << page;
  }
}

// The flag lists in README.md and client/README.md against the flags the parser has: each
// spec flag once, with the value name --help shows, and nothing the parser does not take.
std::string read_source(const std::string& relative) {
  std::ifstream in(std::string(HBAKE_SOURCE_DIR) + "/" + relative);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(SpecFlagsDocs, ReadmeFlagListsAreTheParsers) {
  // README.md: the "spec flags" block, `[--flag VALUE]` each.
  const std::string readme = read_source("README.md");
  const auto start = readme.find("spec flags (");
  ASSERT_NE(start, std::string::npos);
  const std::string block = readme.substr(start, readme.find("```", start) - start);
  std::map<std::string, std::string> listed;
  static const std::regex item(R"(\[(--[a-z][a-z0-9-]*)(?: ([^\]]+))?\])");
  for (auto it = std::sregex_iterator(block.begin(), block.end(), item);
       it != std::sregex_iterator(); ++it)
    EXPECT_TRUE(listed.emplace((*it)[1], (*it)[2]).second) << (*it)[1] << " twice";
  std::map<std::string, std::string> expected = {{"--spec", "FILE"}, {"--albedo", "FILE"}};
  for (const auto& f : hbake::spec::spec_fields())
    if (f.flag)
      expected[f.flag] = f.flag_style == hbake::spec::FlagStyle::set_true ||
                                 f.flag_style == hbake::spec::FlagStyle::set_false
                             ? ""
                             : hbake::cli::flag_value_name(f);
  EXPECT_EQ(listed, expected);

  // client/README.md: the flag table's first column.
  const std::string client = read_source("client/README.md");
  const auto table = client.find("| flag | field |");
  ASSERT_NE(table, std::string::npos);
  const std::string rows = client.substr(table, client.find("\n\n", table) - table);
  std::set<std::string> in_table;
  static const std::regex flag(R"(`(--[a-z][a-z0-9-]*))");
  std::istringstream lines(rows);
  for (std::string line; std::getline(lines, line);) {
    const std::string first = line.substr(0, line.find('|', 1));
    for (auto it = std::sregex_iterator(first.begin(), first.end(), flag);
         it != std::sregex_iterator(); ++it)
      in_table.insert((*it)[1]);
  }
  EXPECT_EQ(in_table, library_flags());
}

}  // namespace
