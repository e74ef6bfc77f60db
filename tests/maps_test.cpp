// The map table (bake/maps.hpp) and the one path from a baked map to a file and back
// (bake/map_file.hpp): names, channels, value encodings, and that every map converts between
// every format with its values intact (what the service's download conversion relies on).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "bake/map_file.hpp"
#include "bake/maps.hpp"
#include "bake/planner.hpp"
#include "bake/spec.hpp"
#include "common/error.hpp"
#include "io/map_writer.hpp"

namespace hbake {
namespace {

TEST(MapTable, NamesAreUniqueAndFoundByName) {
  std::set<std::string> names;
  for (const MapDescriptor& d : map_table()) {
    EXPECT_TRUE(names.insert(d.name).second) << d.name;
    ASSERT_NE(find_map(d.name), nullptr);
    EXPECT_EQ(find_map(d.name)->kind, d.kind);
    EXPECT_STREQ(map_name(d.kind), d.name);
    EXPECT_EQ(d.surface != nullptr, d.source == MapSource::surface) << d.name;
  }
  EXPECT_EQ(find_map("glow"), nullptr);
  EXPECT_EQ(map_names().size(), map_table().size());
}

// EXR sorts channels by name: the horizon map's names must sort in azimuth order.
TEST(MapTable, HorizonChannelNamesSortInAzimuthOrder) {
  for (int k : {1, 8, 10, 32, 64}) {
    const auto names = horizon_channel_names(k);
    ASSERT_EQ(static_cast<int>(names.size()), k);
    auto sorted = names;
    std::sort(sorted.begin(), sorted.end());
    EXPECT_EQ(sorted, names) << k;
  }
  EXPECT_EQ(horizon_channel_names(32).front(), "h00");
  EXPECT_EQ(horizon_channel_names(32).back(), "h31");
}

TEST(MapTable, PlannerTakesAccumulatorsFromTheTable) {
  BakeSpec s;
  s.outputs = {MapKind::curvature};
  Plan p = plan_bake(s);
  EXPECT_FALSE(p.horizon_integrate);
  EXPECT_FALSE(p.normals);
  EXPECT_EQ(p.surface_maps, std::vector<MapKind>{MapKind::curvature});
  s.outputs = {MapKind::ao, MapKind::shadowed_normal, MapKind::bent_normal};
  p = plan_bake(s);
  EXPECT_EQ(p.accumulators, (std::vector<Accumulator>{Accumulator::c, Accumulator::ao}));
}

MapImage filled(MapKind kind, const BakeSpec& spec, int w, int h, float lo, float hi) {
  MapImage m = make_map(kind, spec, w, h);
  for (std::size_t i = 0; i < m.pixels.size(); ++i)
    m.pixels[i] = lo + (hi - lo) * static_cast<float>((i * 37) % 101) / 100.0f;
  return m;
}

// The encodings, exactly: signed maps 0.5 v + 0.5, unit maps as they are, curvature
// 0.5 + 0.5 k / k_max with k_max in the header; and back.
TEST(MapTable, FileValuesFollowTheEncoding) {
  BakeSpec spec;
  const MapImage n = filled(MapKind::normal, spec, 4, 2, -1.0f, 1.0f);
  const MapImage n_off = to_file_values(n, true);
  EXPECT_EQ(n_off.attributes.at("hbake:encoding"), "offset");
  for (std::size_t i = 0; i < n.pixels.size(); ++i)
    EXPECT_FLOAT_EQ(n_off.pixels[i], 0.5f * n.pixels[i] + 0.5f);
  EXPECT_EQ(to_file_values(n, false).pixels, n.pixels);

  const MapImage r = filled(MapKind::rnm, spec, 4, 2, 0.0f, 0.9f);
  const MapImage r_off = to_file_values(r, true);
  EXPECT_EQ(r_off.pixels, r.pixels);  // unit values are stored as they are
  // ... and say nothing about an encoding: they have none (only signed maps carry one).
  EXPECT_EQ(r_off.attributes.count("hbake:encoding"), 0u);
  EXPECT_EQ(to_file_values(n, false).attributes.at("hbake:encoding"), "signed");

  const MapImage k = filled(MapKind::curvature, spec, 4, 2, -0.2f, 0.1f);
  const MapImage k_off = to_file_values(k, true);
  const double k_max = std::stod(k_off.attributes.at("hbake:k_max"));
  EXPECT_NEAR(k_max, 0.2, 1e-7);
  for (std::size_t i = 0; i < k.pixels.size(); ++i)
    EXPECT_NEAR(k_off.pixels[i], 0.5 + 0.5 * k.pixels[i] / k_max, 1e-6);
  const MapImage k_back = from_file_values(k_off, MapKind::curvature);
  for (std::size_t i = 0; i < k.pixels.size(); ++i)
    EXPECT_NEAR(k_back.pixels[i], k.pixels[i], 1e-6);
}

// Every map, stored in every format, converts to every other format with its values as baked
// (to the stored file's quantisation): the service's download conversion.
TEST(MapFile, EveryMapConvertsBetweenEveryFormat) {
  const io::FileFormat formats[] = {io::FileFormat::exr, io::FileFormat::png16,
                                    io::FileFormat::tiff16};
  for (const MapDescriptor& d : map_table()) {
    BakeSpec spec;
    spec.horizon.map_azimuths = 4;  // fits a 16-bit file
    spec.scene = parse_scene(       // two fixed lights: the shadow map's channels
        {{"lights",
          {{{"type", "directional"}, {"elevation", 30}, {"azimuth", 10}},
           {{"type", "directional"}, {"elevation", 50}, {"azimuth", 200}}}}},
        "scene");
    spec.format.type = io::PixelType::float32;
    const float lo = d.encoding == MapEncoding::unit ? 0.0f : -1.0f;
    const float hi = d.kind == MapKind::curvature ? 0.3f : 1.0f;
    const MapImage baked =
        filled(d.kind, spec, 5, 3, lo * (d.kind == MapKind::curvature ? 0.5f : 1.0f), hi);
    for (io::FileFormat stored : formats) {
      spec.format.file = stored;
      const EncodedFile f = encode_map_file(baked, spec, "test:0 (test)");
      EXPECT_EQ(f.file, std::string(d.name) + io::file_extension(stored));
      const double tol = stored == io::FileFormat::exr ? 1e-7 : 2.0 / 65535.0 * (hi - lo + 1);
      for (io::FileFormat target : formats) {
        BakeSpec job = spec;
        const EncodedFile out = convert_map_file(f.bytes, f.file, d.kind, job, io::FileFormat::exr);
        const MapImage back = io::decode_map(out.bytes, out.file);
        ASSERT_EQ(back.pixels.size(), baked.pixels.size()) << d.name;
        for (std::size_t i = 0; i < baked.pixels.size(); ++i)
          ASSERT_NEAR(back.pixels[i], baked.pixels[i], tol)
              << d.name << " stored " << f.file << " texel value " << i;
        EXPECT_EQ(back.attributes.at("hbake:map"), d.name);
        const EncodedFile t = convert_map_file(f.bytes, f.file, d.kind, job, target);
        EXPECT_EQ(t.file, std::string(d.name) + io::file_extension(target));
        EXPECT_FALSE(t.bytes.empty());
      }
    }
  }
}

TEST(MapFile, HorizonHeaderListsTheAzimuths) {
  BakeSpec spec;
  spec.outputs = {MapKind::horizon};
  spec.horizon.map_azimuths = 8;
  const EncodedFile f =
      encode_map_file(make_map(MapKind::horizon, spec, 2, 2), spec, "test:0 (test)");
  const MapImage back = io::decode_map(f.bytes, f.file);
  EXPECT_EQ(back.attributes.at("hbake:horizon_azimuths"), "0,45,90,135,180,225,270,315");
  EXPECT_EQ(back.channel_names,
            (std::vector<std::string>{"h00", "h01", "h02", "h03", "h04", "h05", "h06", "h07"}));
}

// format.compression "auto" (the default) writes multi-channel maps with PIZ and one-channel
// maps with ZIP (docs/encode-benchmarks.md); a compression the spec names is used for every map.
TEST(MapFile, AutoCompressionFollowsTheMapShapeAndANamedOneWins) {
  BakeSpec spec = parse_spec(
      nlohmann::json{{"outputs", {"normal", "shadowed_normal", "ao", "bent_normal", "rnm"}}});
  EXPECT_EQ(spec.format.compression, "auto");
  auto written = [&](MapKind kind) {
    const EncodedFile f = encode_map_file(make_map(kind, spec, 8, 4), spec, "test:0 (test)");
    return io::decode_map(f.bytes, f.file).attributes.at("compression");
  };
  for (MapKind k : {MapKind::normal, MapKind::shadowed_normal, MapKind::bent_normal, MapKind::rnm})
    EXPECT_EQ(written(k), "piz") << map_name(k);
  EXPECT_EQ(written(MapKind::ao), "zip");
  spec.format.compression = "zips";
  EXPECT_EQ(written(MapKind::normal), "zips");
  EXPECT_EQ(written(MapKind::ao), "zips");
}

TEST(MapFile, ContentTypesAndExtensions) {
  EXPECT_STREQ(content_type(io::FileFormat::exr), "image/x-exr");
  EXPECT_STREQ(content_type(io::FileFormat::png16), "image/png");
  EXPECT_STREQ(content_type(io::FileFormat::tiff16), "image/tiff");
  EXPECT_EQ(format_of_file("ao.tif"), io::FileFormat::tiff16);
  EXPECT_EQ(format_of_file("ao.png"), io::FileFormat::png16);
  EXPECT_EQ(format_of_file("ao.exr"), io::FileFormat::exr);
  EXPECT_EQ(format_of_file("ao.jpg"), std::nullopt);
}

}  // namespace
}  // namespace hbake
