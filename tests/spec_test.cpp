// The spec parser: defaults, presets, overrides, and an error naming the field for every kind
// of bad input.
#include <gtest/gtest.h>

#include "bake/spec.hpp"
#include "common/error.hpp"
#include "spec/spec_fields.hpp"

namespace hbake {
namespace {

using nlohmann::json;

// Parses and returns the error's (field, message); fails the test when parsing succeeds.
std::pair<std::string, std::string> error_of(const json& j) {
  try {
    parse_spec(j);
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::invalid_spec);
    return {e.field(), e.what()};
  }
  ADD_FAILURE() << "accepted " << j.dump();
  return {};
}

TEST(Spec, EmptyObjectGivesProductionDefaults) {
  const BakeSpec s = parse_spec(json::object());
  EXPECT_EQ(s.quality, Quality::production);
  EXPECT_EQ(s.horizon.algorithm, Algorithm::sweep);
  EXPECT_EQ(s.horizon.directions, 32);
  EXPECT_EQ(s.horizon.steps, 64);
  EXPECT_FALSE(s.horizon.max_distance.has_value());
  EXPECT_EQ(s.borders, Borders::wrap);
  EXPECT_DOUBLE_EQ(s.depth, 0.05);
  EXPECT_TRUE(s.wants(MapKind::shadowed_normal));
  EXPECT_EQ(s.format.type, io::PixelType::half);
  EXPECT_FALSE(s.format.normal_y_down);
  EXPECT_EQ(s.priority, 50);
}

// A spec built in code (tests, tools) gets what users get: the production preset's horizons,
// so code that does not name an algorithm exercises the sweep, not the march.
TEST(Spec, SpecBuiltInCodeDefaultsToTheProductionPreset) {
  const BakeSpec in_code;
  const HorizonSettings& code = in_code.horizon;
  const HorizonSettings production = preset_horizon(Quality::production);
  EXPECT_EQ(code.algorithm, Algorithm::sweep);
  EXPECT_EQ(code.algorithm, production.algorithm);
  EXPECT_EQ(code.directions, production.directions);
  EXPECT_EQ(code.steps, production.steps);  // for a spec that switches to the march
  EXPECT_EQ(code.max_distance, production.max_distance);
  EXPECT_EQ(code.map_azimuths, production.map_azimuths);
  EXPECT_EQ(in_code.to_json(), parse_spec(json::object()).to_json());
}

TEST(Spec, PresetsExpandAndExplicitFieldsOverride) {
  EXPECT_EQ(parse_spec(json{{"quality", "draft"}}).horizon.directions, 16);
  const BakeSpec r = parse_spec(json{{"quality", "reference"}});
  EXPECT_EQ(r.horizon.algorithm, Algorithm::exact);
  EXPECT_GE(r.horizon.directions, 1024);
  const BakeSpec o =
      parse_spec(json{{"quality", "draft"}, {"horizon", {{"directions", 48}, {"steps", 20}}}});
  EXPECT_EQ(o.horizon.directions, 48);
  EXPECT_EQ(o.horizon.steps, 20);
}

TEST(Spec, NormalisedJsonRoundTrips) {
  const json in = {{"outputs", {"ao", "horizon"}},
                   {"depth", 0.2},
                   {"borders", "clamp"},
                   {"horizon", {{"max_distance", 0.25}, {"map_azimuths", 4}}},
                   {"format", {{"normal_y", "-Y"}, {"type", "float"}, {"file", "png16"}}},
                   {"bent_normal", {{"weighting", "uniform"}}}};
  const BakeSpec a = parse_spec(in);
  const BakeSpec b = parse_spec(a.to_json());
  EXPECT_EQ(a.to_json(), b.to_json());
  EXPECT_EQ(b.borders, Borders::clamp);
  EXPECT_DOUBLE_EQ(*b.horizon.max_distance, 0.25);
  EXPECT_TRUE(b.format.normal_y_down);
  EXPECT_EQ(b.format.file, io::FileFormat::png16);
  EXPECT_EQ(b.bent_weighting, BentWeighting::uniform);
}

TEST(Spec, EnginePresetsSetTheConvention) {
  EXPECT_TRUE(parse_spec(json{{"format", {{"preset", "unreal"}}}}).format.normal_y_down);
  EXPECT_FALSE(parse_spec(json{{"format", {{"preset", "unity"}}}}).format.normal_y_down);
  EXPECT_FALSE(parse_spec(json{{"format", {{"preset", "gltf"}}}}).format.normal_y_down);
}

TEST(Spec, ErrorsNameTheField) {
  EXPECT_EQ(error_of(json::array()).first, "spec");
  EXPECT_EQ(error_of(json{{"colour", 1}}).first, "colour");
  EXPECT_EQ(error_of(json{{"", 100}}).first, "\"\"");  // found by fuzz_spec
  EXPECT_EQ(error_of(json{{"horizon", {{"", 1}}}}).first, "horizon.\"\"");
  EXPECT_EQ(error_of(json{{"horizon", {{"dirs", 3}}}}).first, "horizon.dirs");
  EXPECT_EQ(error_of(json{{"depth", "deep"}}).first, "depth");
  EXPECT_EQ(error_of(json{{"depth", 0}}).first, "depth");
  EXPECT_EQ(error_of(json{{"depth", -1.0}}).first, "depth");
  EXPECT_EQ(error_of(json{{"borders", "mirror"}}).first, "borders");
  EXPECT_EQ(error_of(json{{"outputs", json::array()}}).first, "outputs");
  EXPECT_EQ(error_of(json{{"outputs", {"ao", "glow"}}}).first, "outputs[1]");
  EXPECT_EQ(error_of(json{{"outputs", {"ao", "ao"}}}).first, "outputs[1]");
  EXPECT_EQ(error_of(json{{"horizon", {{"directions", 0}}}}).first, "horizon.directions");
  EXPECT_EQ(error_of(json{{"horizon", {{"directions", 2.5}}}}).first, "horizon.directions");
  EXPECT_EQ(error_of(json{{"horizon", {{"steps", 100000}}}}).first, "horizon.steps");
  EXPECT_EQ(error_of(json{{"horizon", {{"max_distance", -2}}}}).first, "horizon.max_distance");
  EXPECT_EQ(error_of(json{{"horizon", 5}}).first, "horizon");
  EXPECT_EQ(error_of(json{{"format", {{"compression", "dwaa"}}}}).first, "format.compression");
  EXPECT_EQ(error_of(json{{"format", {{"normal_y", "Y"}}}}).first, "format.normal_y");
  EXPECT_EQ(error_of(json{{"priority", 101}}).first, "priority");
  EXPECT_EQ(error_of(json{{"channel", "Q"}}).first, "channel");
  EXPECT_EQ(error_of(json{{"curvature", {{"radius", 0}}}}).first, "curvature.radius");
  EXPECT_EQ(error_of(json{{"curvature", {{"radius", 17}}}}).first, "curvature.radius");
  EXPECT_EQ(error_of(json{{"curvature", {{"sigma", 1}}}}).first, "curvature.sigma");
}

// Fewer than 4 directions cannot represent the hemisphere (|c| reached 1.13 at D = 1 in fuzzing).
TEST(Spec, AtLeastFourDirections) {
  for (int d : {1, 2, 3})
    EXPECT_EQ(error_of(json{{"horizon", {{"directions", d}}}}).first, "horizon.directions") << d;
  EXPECT_EQ(parse_spec(json{{"horizon", {{"directions", 4}}}}).horizon.directions, 4);
}

// A 16-bit file holds at most 4 channels: a horizon map with more is refused at validation,
// naming format.file, not after the bake in the writer.
TEST(Spec, SixteenBitFilesRefuseMapsWithMoreThanFourChannels) {
  for (const char* file : {"png16", "tiff16"}) {
    const auto [field, message] =
        error_of(json{{"outputs", {"horizon"}}, {"format", {{"file", file}}}});
    EXPECT_EQ(field, "format.file") << file;
    EXPECT_NE(message.find("horizon"), std::string::npos) << message;
    EXPECT_NO_THROW(parse_spec(json{{"outputs", {"horizon", "ao"}},
                                    {"horizon", {{"map_azimuths", 4}}},
                                    {"format", {{"file", file}}}}));
  }
  EXPECT_NO_THROW(parse_spec(json{{"outputs", {"horizon"}}, {"format", {{"file", "exr"}}}}));
}

TEST(Spec, CurvatureIsAMapWithARadius) {
  const BakeSpec s = parse_spec(json{{"outputs", {"curvature"}}, {"curvature", {{"radius", 3}}}});
  EXPECT_TRUE(s.wants(MapKind::curvature));
  EXPECT_EQ(s.params.integer("curvature.radius"), 3);
  EXPECT_EQ(parse_spec(json::object()).params.integer("curvature.radius"), 1);
  EXPECT_EQ(parse_spec(s.to_json()).params.integer("curvature.radius"), 3);
}

TEST(Spec, MessagesSayWhatIsAllowed) {
  EXPECT_NE(error_of(json{{"borders", "mirror"}}).second.find("wrap, clamp"), std::string::npos);
  EXPECT_NE(error_of(json{{"priority", 101}}).second.find("[0, 100]"), std::string::npos);
  const auto sweep = error_of(json{{"horizon", {{"algorithm", "sweep"}, {"max_distance", 0.25}}}});
  EXPECT_EQ(sweep.first, "horizon.max_distance");
  EXPECT_NE(sweep.second.find("unlimited range"), std::string::npos);
}

TEST(Spec, SweepIsAcceptedAndARadiusSelectsTheMarch) {
  EXPECT_EQ(parse_spec(json{{"horizon", {{"algorithm", "sweep"}}}}).horizon.algorithm,
            Algorithm::sweep);
  EXPECT_EQ(parse_spec(json{{"quality", "draft"}}).horizon.algorithm, Algorithm::sweep);
  // The presets' sweep has no radius: asking for one without naming an algorithm marches.
  EXPECT_EQ(parse_spec(json{{"horizon", {{"max_distance", 0.25}}}}).horizon.algorithm,
            Algorithm::march);
  EXPECT_EQ(parse_spec(json{{"horizon", {{"algorithm", "march"}}}}).horizon.algorithm,
            Algorithm::march);
}

TEST(Spec, RnmOutputAndShadowedOption) {
  const BakeSpec d = parse_spec(json{{"outputs", {"rnm"}}});
  EXPECT_TRUE(d.wants(MapKind::rnm));
  EXPECT_TRUE(d.rnm_shadowed);  // METHOD 5: self-shadowed by default
  const BakeSpec c = parse_spec(json{{"outputs", {"rnm"}}, {"rnm", {{"shadowed", false}}}});
  EXPECT_FALSE(c.rnm_shadowed);
  EXPECT_EQ(parse_spec(c.to_json()).to_json(), c.to_json());
  EXPECT_EQ(error_of(json{{"rnm", {{"shadowed", 1}}}}).first, "rnm.shadowed");
  EXPECT_EQ(error_of(json{{"rnm", {{"weighting", "x"}}}}).first, "rnm.weighting");
  EXPECT_EQ(error_of(json{{"rnm", true}}).first, "rnm");
  EXPECT_FALSE(d.preview);
  EXPECT_TRUE(parse_spec(json{{"preview", true}}).preview);
  EXPECT_EQ(error_of(json{{"preview", "yes"}}).first, "preview");
}

// The field table (server/spec) is the spec's one definition: a spec without keys holds every
// row's default, and every choice of every row parses and normalises back to itself (the enums
// are in the order of their choices).
json at_path(const json& j, const spec::SpecField& f) {
  const std::string group(f.group()), name(f.name());
  return group.empty() ? j.at(name) : j.at(group).at(name);
}

json spec_with(const spec::SpecField& f, const json& v) {
  const std::string group(f.group()), name(f.name());
  return group.empty() ? json{{name, v}} : json{{group, {{name, v}}}};
}

TEST(SpecTable, ASpecWithoutKeysHoldsEveryDefault) {
  const json d = parse_spec(json::object()).to_json();
  int checked = 0;
  for (const spec::SpecField& f : spec::spec_fields()) {
    if (!f.normalised || f.kind == spec::FieldKind::map_list || f.kind == spec::FieldKind::scene)
      continue;
    EXPECT_EQ(at_path(d, f), f.fallback) << f.key;
    ++checked;
  }
  EXPECT_GE(checked, 19);
}

TEST(SpecTable, EveryChoiceNormalisesToItself) {
  for (const spec::SpecField& f : spec::spec_fields()) {
    if (f.kind != spec::FieldKind::choice || !f.normalised) continue;
    for (const std::string& c : f.choices) {
      const json s = spec_with(f, c);
      EXPECT_EQ(at_path(parse_spec(s).to_json(), f), c) << f.key;
    }
  }
}

TEST(SpecTable, EveryRowHasAFlagOrSaysWhyNot) {
  for (const spec::SpecField& f : spec::spec_fields()) {
    if (f.flag_style == spec::FlagStyle::none) {
      // Set in a spec file only: encoding, compression and the engine preset.
      EXPECT_TRUE(f.group() == "format") << f.key << " has no flag";
      continue;
    }
    EXPECT_EQ(std::string(f.flag).rfind("--", 0), 0u) << f.key;
    EXPECT_FALSE(std::string(f.flag_help).empty()) << f.key;
  }
}

TEST(SpecTable, MapParametersLiveInParams) {
  BakeSpec s = parse_spec(json{{"curvature", {{"radius", 5}}}});
  EXPECT_EQ(s.params.integer("curvature.radius"), 5);
  EXPECT_EQ(s.to_json()["curvature"]["radius"], 5);
  EXPECT_THROW(s.params.set("depth", 1.0), std::logic_error);  // a member, not a parameter
  EXPECT_THROW(s.params.integer("no.such"), std::logic_error);
}

}  // namespace
}  // namespace hbake
