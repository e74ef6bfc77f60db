// Height decoding and map encoding (server/io). Fixtures in tests/data are described in
// tests/data/README.md; everything else is made here with encode_map or by hand.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "common/error.hpp"
#include "common/height_field.hpp"
#include "io/height_reader.hpp"
#include "io/map_writer.hpp"

namespace hbake::io {
namespace {

using Bytes = std::vector<std::byte>;

std::filesystem::path data_dir() {
  if (const char* env = std::getenv("HBAKE_TEST_DATA"); env != nullptr && *env != '\0') return env;
  return std::filesystem::path(__FILE__).parent_path() / "data";
}

Bytes slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in.good()) << "missing fixture " << path;
  std::vector<char> chars{std::istreambuf_iterator<char>(in), {}};
  Bytes out(chars.size());
  for (std::size_t i = 0; i < chars.size(); ++i) out[i] = static_cast<std::byte>(chars[i]);
  return out;
}

Bytes fixture(const std::string& name) {
  return slurp(data_dir() / name);
}

MapImage make_map(int w, int h, std::vector<std::string> channels, std::vector<float> pixels,
                  bool is_signed = false) {
  MapImage m;
  m.name = "test";
  m.width = w;
  m.height = h;
  m.channel_names = std::move(channels);
  m.pixels = std::move(pixels);
  m.is_signed = is_signed;
  return m;
}

WriteOptions as(FileFormat f, PixelType t = PixelType::half, std::string compression = "zip") {
  WriteOptions o;
  o.format = f;
  o.pixel_type = t;
  o.compression = std::move(compression);
  return o;
}

ReadOptions channel(const std::string& c) {
  ReadOptions o;
  o.channel = c;
  return o;
}

// Runs `fn`, expects an hbake::Error with `code`, returns its message.
std::string error_of(const std::function<void()>& fn, ErrorCode code) {
  try {
    fn();
  } catch (const Error& e) {
    EXPECT_EQ(error_code_name(e.code()), std::string(error_code_name(code))) << e.what();
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not an hbake::Error: " << e.what();
    return {};
  }
  ADD_FAILURE() << "no error thrown, expected " << error_code_name(code);
  return {};
}

// --- hand-made PNG headers (valid signature and CRCs, no real pixel data) ---

std::uint32_t crc32(const std::vector<std::uint8_t>& data) {
  std::uint32_t c = 0xffffffffu;
  for (std::uint8_t b : data) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return ~c;
}

void put_be32(std::vector<std::uint8_t>& v, std::uint32_t x) {
  for (int i = 3; i >= 0; --i) v.push_back(static_cast<std::uint8_t>(x >> (8 * i)));
}

void put_chunk(std::vector<std::uint8_t>& png, const char* type, std::vector<std::uint8_t> data) {
  put_be32(png, static_cast<std::uint32_t>(data.size()));
  std::vector<std::uint8_t> body(type, type + 4);
  body.insert(body.end(), data.begin(), data.end());
  png.insert(png.end(), body.begin(), body.end());
  put_be32(png, crc32(body));
}

// An 8-bit greyscale PNG claiming w x h: IHDR, a token IDAT (libpng's header parse stops
// there) and IEND. Decoding its pixels would fail, so only a header check can reject it.
Bytes png_claiming(std::uint32_t w, std::uint32_t h) {
  std::vector<std::uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<std::uint8_t> ihdr;
  put_be32(ihdr, w);
  put_be32(ihdr, h);
  ihdr.insert(ihdr.end(), {8, 0, 0, 0, 0});  // bit depth 8, greyscale, deflate, no filter/interlace
  put_chunk(png, "IHDR", ihdr);
  put_chunk(png, "IDAT", {0x78, 0x9c, 0, 0, 0, 0});
  put_chunk(png, "IEND", {});
  Bytes out(png.size());
  for (std::size_t i = 0; i < png.size(); ++i) out[i] = static_cast<std::byte>(png[i]);
  return out;
}

Bytes truncated(const Bytes& b, std::size_t keep) {
  return Bytes(b.begin(), b.begin() + keep);
}

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

// ---------------------------------------------------------------- EXR encoding

TEST(MapWriter, FloatExrRoundTripsExactlyWithNamesAndAttributes) {
  MapImage m =
      make_map(3, 2, {"R", "G", "B"},
               {-1.0f, 0.0f, 1.0f, 0.1234567f, -0.987654f, 3.5f, 1e-7f, 0.5f, -0.25f, 42.0f,
                0.333333f, -1e6f, 0.7071068f, -0.7071068f, 0.0f, 1e30f, -1e-30f, 0.999999f});
  m.attributes["hbake:spec"] = R"({"outputs":["normal"],"depth":0.05})";
  m.attributes["hbake:version"] = "0.1.0";
  m.attributes["hbake:normal_y"] = "+Y";
  const Bytes exr = encode_map(m, as(FileFormat::exr, PixelType::float32));

  const MapImage back = decode_map(exr, "normal.exr");
  EXPECT_EQ(back.name, "normal");
  EXPECT_EQ(back.width, 3);
  EXPECT_EQ(back.height, 2);
  EXPECT_EQ(back.channel_names, (std::vector<std::string>{"R", "G", "B"}));
  ASSERT_EQ(back.pixels.size(), m.pixels.size());
  for (std::size_t i = 0; i < m.pixels.size(); ++i) EXPECT_EQ(back.pixels[i], m.pixels[i]) << i;
  EXPECT_EQ(back.attributes.at("hbake:spec"), m.attributes.at("hbake:spec"));
  EXPECT_EQ(back.attributes.at("hbake:version"), "0.1.0");
  EXPECT_EQ(back.attributes.at("hbake:normal_y"), "+Y");
  EXPECT_EQ(back.attributes.at("compression"), "zip");
}

TEST(MapWriter, HalfExrStoresHalfPrecision) {
  // 0.1234567 lies between halves 2022/16384 and 2023/16384; float storage would keep it.
  MapImage m = make_map(2, 1, {"Y"}, {0.1234567f, -0.75f});
  const MapImage back = decode_map(encode_map(m, as(FileFormat::exr, PixelType::half)), "ao.exr");
  EXPECT_EQ(back.channel_names, (std::vector<std::string>{"Y"}));
  ASSERT_EQ(back.pixels.size(), 2u);
  EXPECT_EQ(back.pixels[0], 2023.0f / 16384.0f);
  EXPECT_NE(back.pixels[0], m.pixels[0]);
  EXPECT_NEAR(back.pixels[0], m.pixels[0], 1e-3);
  EXPECT_EQ(back.pixels[1], -0.75f);  // exactly representable: signed values kept as is
}

TEST(MapWriter, EveryLosslessCompressionRoundTripsAndIsRecorded) {
  std::vector<float> px(16 * 8 * 3);
  for (std::size_t i = 0; i < px.size(); ++i) px[i] = std::sin(0.37f * static_cast<float>(i));
  const MapImage m = make_map(16, 8, {"R", "G", "B"}, px, true);
  for (const char* c : {"none", "zip", "zips", "piz"}) {
    const MapImage back =
        decode_map(encode_map(m, as(FileFormat::exr, PixelType::float32, c)), "n.exr");
    EXPECT_EQ(back.pixels, m.pixels) << c;
    EXPECT_EQ(back.attributes.at("compression"), c);
  }
}

TEST(MapWriter, LossyOrUnknownCompressionIsRejected) {
  const MapImage m = make_map(1, 1, {"Y"}, {0.5f});
  for (const char* c : {"dwaa", "b44", "pxr24", "zlib"}) {
    try {
      encode_map(m, as(FileFormat::exr, PixelType::half, c));
      ADD_FAILURE() << c << " accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::invalid_spec) << c;
      EXPECT_EQ(e.field(), "format.compression");
    }
  }
}

TEST(MapWriter, BytesAreReproducible) {
  // No time stamp: the EXR and TIFF writers add "DateTime" unless told not to.
  MapImage m = make_map(2, 2, {"R", "G", "B"}, std::vector<float>(12, 0.25f));
  m.attributes["hbake:device"] = "pthread";
  for (FileFormat f : {FileFormat::exr, FileFormat::tiff16, FileFormat::png16}) {
    const Bytes a = encode_map(m, as(f));
    EXPECT_EQ(a, encode_map(m, as(f)));
    const MapImage back = decode_map(a, std::string("x") + file_extension(f));
    EXPECT_EQ(back.attributes.count("DateTime"), 0u) << file_extension(f);
  }
}

TEST(MapWriter, RejectsBadMaps) {
  EXPECT_NE(error_of(
                [] {
                  encode_map(make_map(2, 2, {"Y"}, {1.0f, 2.0f, 3.0f}));
                },
                ErrorCode::internal)
                .find("3 values"),
            std::string::npos);
  error_of([] { encode_map(make_map(1, 1, {"R", "R"}, {1.0f, 2.0f})); }, ErrorCode::internal);
  error_of([] { encode_map(make_map(0, 1, {"Y"}, {})); }, ErrorCode::internal);
  const MapImage five = make_map(1, 1, {"R", "G", "B", "A", "Z"}, {0, 0, 0, 0, 0});
  error_of([&] { encode_map(five, as(FileFormat::png16)); }, ErrorCode::invalid_spec);
  error_of([&] { encode_map(five, as(FileFormat::tiff16)); }, ErrorCode::invalid_spec);
  EXPECT_EQ(decode_map(encode_map(five), "five.exr").channels(), 5);  // EXR takes any count
}

TEST(MapWriter, EachFormatWritesItsOwnContainer) {
  const MapImage m = make_map(1, 1, {"Y"}, {0.5f});
  const auto starts = [](const Bytes& b, std::initializer_list<int> magic) {
    std::size_t i = 0;
    for (int c : magic)
      if (i >= b.size() || b[i++] != static_cast<std::byte>(c)) return false;
    return true;
  };
  EXPECT_TRUE(starts(encode_map(m, as(FileFormat::exr)), {0x76, 0x2f, 0x31, 0x01}));
  EXPECT_TRUE(starts(encode_map(m, as(FileFormat::png16)), {0x89, 'P', 'N', 'G'}));
  const Bytes tif = encode_map(m, as(FileFormat::tiff16));
  EXPECT_TRUE(starts(tif, {'I', 'I', 42, 0}) || starts(tif, {'M', 'M', 0, 42}));
}

TEST(MapWriter, FileExtensions) {
  EXPECT_STREQ(file_extension(FileFormat::exr), ".exr");
  EXPECT_STREQ(file_extension(FileFormat::png16), ".png");
  EXPECT_STREQ(file_extension(FileFormat::tiff16), ".tif");
}

// ---------------------------------------------------------------- 16-bit PNG/TIFF encoding

// Offset encoding is the map table's (maps.hpp to_file_values, tested in maps_test.cpp): the
// writer refuses signed values in a 16-bit file instead of guessing an encoding.
TEST(MapWriter, SixteenBitFilesRefuseSignedValues) {
  const MapImage m = make_map(2, 1, {"Y"}, {-1.0f, 1.0f}, true);
  error_of([&] { encode_map(m, as(FileFormat::png16)); }, ErrorCode::internal);
  error_of([&] { encode_map(m, as(FileFormat::tiff16)); }, ErrorCode::internal);
}

TEST(MapWriter, Png16StoresUnsignedMapsAsIsClamped) {
  const MapImage m = make_map(4, 1, {"Y"}, {0.25f, 1.5f, -0.1f, 1.0f / 3.0f});
  const HeightField h = read_height_memory(encode_map(m, as(FileFormat::png16)), "ao.png");
  EXPECT_EQ(h.values, (std::vector<float>{16384.0f / 65535.0f, 1.0f, 0.0f, 21845.0f / 65535.0f}));
}

TEST(MapWriter, Tiff16StoresEveryChannelAndItsAttributes) {
  // 2 x 1 RGB map; each channel read back separately by index; the attributes survive.
  MapImage m = make_map(2, 1, {"R", "G", "B"}, {0.0f, 0.5f, 1.0f, 0.75f, 0.25f, 0.625f});
  m.attributes["hbake:map"] = "normal";
  m.attributes["hbake:encoding"] = "offset";
  const Bytes tif = encode_map(m, as(FileFormat::tiff16));
  const float want[2][3] = {{0.0f, 32768.0f / 65535.0f, 1.0f},
                            {49151.0f / 65535.0f, 16384.0f / 65535.0f, 40959.0f / 65535.0f}};
  for (int c = 0; c < 3; ++c) {
    const HeightField h = read_height_memory(tif, "n.tif", channel(std::to_string(c)));
    ASSERT_EQ(h.width, 2);
    EXPECT_EQ(h.values[0], want[0][c]) << c;
    EXPECT_EQ(h.values[1], want[1][c]) << c;
  }
  const MapImage back = decode_map(tif, "n.tif");
  EXPECT_EQ(back.attributes.at("hbake:map"), "normal");
  EXPECT_EQ(back.attributes.at("hbake:encoding"), "offset");
}

TEST(MapWriter, AlphaIsNotPremultipliedOnWriteOrRead) {
  // OIIO divides colour by alpha when writing RGBA PNG unless told the data is unassociated.
  const MapImage m =
      make_map(2, 1, {"R", "G", "B", "A"}, {0.8f, 0.4f, 0.2f, 0.5f, 0.6f, 0.3f, 0.1f, 0.0f});
  for (FileFormat f : {FileFormat::png16, FileFormat::tiff16}) {
    const Bytes b = encode_map(m, as(f));
    const MapImage back = decode_map(b, std::string("m") + file_extension(f));
    ASSERT_EQ(back.pixels.size(), 8u);
    for (std::size_t i = 0; i < 8; ++i)
      EXPECT_NEAR(back.pixels[i], m.pixels[i], 0.5 / 65535.0) << file_extension(f) << " " << i;
    const HeightField r = read_height_memory(b, "m.png", channel("R"));
    EXPECT_NEAR(r.values[1], 0.6f, 0.5 / 65535.0);  // under zero alpha
  }
}

// ---------------------------------------------------------------- reading

TEST(HeightReader, EightBitPngIsNormalisedExactlyAndNotLinearised) {
  // Tagged sRGB (sRGB, gAMA, cHRM chunks): 128 must stay 128/255, not 0.2158.
  const HeightField h = read_height_file((data_dir() / "gray8_srgb.png").string());
  ASSERT_EQ(h.width, 4);
  ASSERT_EQ(h.height, 2);
  const int codes[] = {0, 1, 128, 255, 17, 51, 200, 254};
  for (int i = 0; i < 8; ++i)
    EXPECT_EQ(h.values[static_cast<std::size_t>(i)], static_cast<float>(codes[i]) / 255.0f) << i;
  EXPECT_EQ(h.at(2, 0), 128.0f / 255.0f);
  EXPECT_EQ(h.at(1, 1), 51.0f / 255.0f);  // OIIO's own uint8->float gives 0.20000002
}

TEST(HeightReader, FileAndMemoryAgree) {
  const Bytes png = fixture("gray8_srgb.png");
  EXPECT_EQ(read_height_memory(png, "upload.png").values,
            read_height_file((data_dir() / "gray8_srgb.png").string()).values);
}

TEST(HeightReader, SixteenBitPngAndTiff) {
  // Codes 0, 1, 32768, 65535 written exactly by encode_map (v = code / 65535).
  const std::vector<float> v = {0.0f, 1.0f / 65535.0f, 32768.0f / 65535.0f, 1.0f};
  const MapImage m = make_map(2, 2, {"Y"}, v);
  for (FileFormat f : {FileFormat::png16, FileFormat::tiff16}) {
    const HeightField h =
        read_height_memory(encode_map(m, as(f)), std::string("h") + file_extension(f));
    ASSERT_EQ(h.width, 2);
    ASSERT_EQ(h.height, 2);
    EXPECT_EQ(h.values, v) << file_extension(f);
  }
}

TEST(HeightReader, FloatExrIsReturnedUnchanged) {
  const std::vector<float> v = {-3.25f, 0.0f, 0.1234567f, 1.0f, 2.5f, 1e-6f};
  const Bytes exr = encode_map(make_map(3, 2, {"Y"}, v), as(FileFormat::exr, PixelType::float32));
  const HeightField h = read_height_memory(exr, "h.exr");
  EXPECT_EQ(h.width, 3);
  EXPECT_EQ(h.height, 2);
  EXPECT_EQ(h.values, v);
  EXPECT_EQ(h.at(2, 1), 1e-6f);
}

TEST(HeightReader, TiledExrWithPartialEdgeTiles) {
  const HeightField h = read_height_memory(fixture("tiled_float.exr"), "tiled_float.exr");
  ASSERT_EQ(h.width, 5);
  ASSERT_EQ(h.height, 3);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 5; ++x) EXPECT_EQ(h.at(x, y), x + 0.25f * y - 1.0f) << x << "," << y;
}

TEST(HeightReader, OnlyTheFirstPartsDataWindowIsRead) {
  // Part 0: 2 x 2 at data-window origin (3, 1) inside an 8 x 4 display window; part 1: 3 x 1.
  const HeightField h = read_height_memory(fixture("multipart.exr"), "multipart.exr");
  ASSERT_EQ(h.width, 2);
  ASSERT_EQ(h.height, 2);
  EXPECT_EQ(h.values, (std::vector<float>{1.0f, 2.0f, 3.0f, 4.0f}));
}

TEST(HeightReader, LargeImageReadInSeveralBatchesKeepsRowOrder) {
  // 65536 x 40 float rows are decoded in batches of 32 rows: check rows from both batches.
  const int w = 65536, h = 40;
  std::vector<float> v(static_cast<std::size_t>(w) * h);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<float>(i % 1000) + 0.5f;
  const Bytes exr =
      encode_map(make_map(w, h, {"Y"}, v), as(FileFormat::exr, PixelType::float32, "none"));
  const HeightField f = read_height_memory(exr, "big.exr");
  ASSERT_EQ(f.values.size(), v.size());
  EXPECT_TRUE(f.values == v);
  // A bad texel in the second batch is still located exactly.
  v[static_cast<std::size_t>(35) * w + 65000] = kInf;
  const Bytes bad =
      encode_map(make_map(w, h, {"Y"}, v), as(FileFormat::exr, PixelType::float32, "none"));
  EXPECT_NE(error_of([&] { read_height_memory(bad, "big.exr"); }, ErrorCode::non_finite)
                .find("(65000, 35)"),
            std::string::npos);
}

// ---------------------------------------------------------------- channel choice

float luma(float r, float g, float b) {
  return 0.2126f * r + 0.7152f * g + 0.0722f * b;
}

// Error(invalid_spec) naming the field `channel`; its message.
std::string channel_refusal(const Bytes& image, const std::string& name) {
  try {
    read_height_memory(image, name);
  } catch (const Error& e) {
    EXPECT_EQ(error_code_name(e.code()), std::string("invalid_spec")) << e.what();
    EXPECT_EQ(e.field(), "channel") << e.what();
    const std::string msg = e.what();
    EXPECT_NE(msg.find(name), std::string::npos) << msg;
    EXPECT_NE(msg.find("auto, 0-3, R, G, B, A or Y"), std::string::npos) << msg;
    return msg;
  }
  ADD_FAILURE() << name << ": read with channel auto";
  return {};
}

// A colour image has no one height: auto refuses it and asks for a channel, saying where the
// colours first differ.
TEST(HeightReader, AutoRefusesAnImageWhoseColoursDiffer) {
  const std::string msg = channel_refusal(fixture("rgb8.png"), "rgb8.png");
  EXPECT_NE(msg.find("R, G and B differ (texel (0, 0)"), std::string::npos) << msg;
  // The colours agree except at one texel: that texel is named.
  std::vector<float> v(4 * 4 * 3, 0.5f);
  v[(2 * 4 + 3) * 3 + 2] = 0.75f;  // B of (3, 2)
  const Bytes exr = encode_map(make_map(4, 4, {"R", "G", "B"}, v), as(FileFormat::exr));
  const std::string one = channel_refusal(exr, "one.exr");
  EXPECT_NE(one.find("texel (3, 2)"), std::string::npos) << one;
}

// A grey map saved as RGB or RGBA (alpha constant) reads from channel 0, exactly, and says so.
TEST(HeightReader, AutoReadsAGreyImageSavedAsColour) {
  const std::vector<float> grey = {0.0f, 0.25f, 0.5f, 1.0f, 0.125f, 0.75f, 0.375f, 0.625f};
  std::vector<float> rgba;
  for (float g : grey) rgba.insert(rgba.end(), {g, g, g, 1.0f});
  const Bytes exr = encode_map(make_map(4, 2, {"R", "G", "B", "A"}, rgba),
                               as(FileFormat::exr, PixelType::float32));
  HeightInfo info;
  const HeightField h = read_height_memory(exr, "grey.exr", {}, &info);
  EXPECT_EQ(h.values, grey);
  EXPECT_EQ(info.channel, "R");
  // One channel: that channel, by its name.
  const Bytes y = encode_map(make_map(4, 2, {"Y"}, grey), as(FileFormat::exr, PixelType::float32));
  EXPECT_EQ(read_height_memory(y, "y.exr", {}, &info).values, grey);
  EXPECT_EQ(info.channel, "Y");
  const Bytes z = encode_map(make_map(4, 2, {"Z"}, grey), as(FileFormat::exr, PixelType::float32));
  read_height_memory(z, "z.exr", {}, &info);
  EXPECT_EQ(info.channel, "0");
}

// Grey colour with an alpha that varies: the heights may be in either; auto refuses.
TEST(HeightReader, AutoRefusesAnAlphaThatIsNotConstant) {
  std::vector<float> ga;
  for (int i = 0; i < 16; ++i) ga.insert(ga.end(), {0.5f, i == 9 ? 0.0f : 1.0f});
  const Bytes two = encode_map(make_map(4, 4, {"Y", "A"}, ga), as(FileFormat::png16));
  const std::string msg = channel_refusal(two, "ya.png");
  EXPECT_NE(msg.find("alpha channel A is not constant"), std::string::npos) << msg;
  EXPECT_NE(msg.find("(1, 2)"), std::string::npos) << msg;
  EXPECT_EQ(read_height_memory(two, "ya.png", channel("A")).values.size(), 16u);
}

// Small and constant inputs read, with a warning each; an ordinary one has none.
TEST(HeightReader, DegenerateInputsAreWarnedAbout) {
  HeightInfo info;
  read_height_memory(encode_map(make_map(3, 8, {"Y"}, std::vector<float>(24, 0.25f)),
                                as(FileFormat::exr, PixelType::float32)),
                     "tiny.exr", {}, &info);
  ASSERT_EQ(info.warnings.size(), 2u);
  EXPECT_NE(info.warnings[0].find("3 x 8 texels, smaller than 4 x 4"), std::string::npos);
  EXPECT_NE(info.warnings[1].find("every height is 0.25"), std::string::npos);
  std::vector<float> ramp(16);
  for (int i = 0; i < 16; ++i) ramp[i] = static_cast<float>(i) / 15.0f;
  read_height_memory(encode_map(make_map(4, 4, {"Y"}, ramp), as(FileFormat::exr)), "ok.exr", {},
                     &info);
  EXPECT_TRUE(info.warnings.empty());
  EXPECT_EQ(height_warnings(HeightField{4, 4, std::vector<float>(16, 1.0f)}).size(), 1u);
}

// Y on a colour image is its Rec. 709 luminance (the choice for a colour image used as heights).
TEST(HeightReader, ChannelYIsLuminanceForRgb) {
  HeightInfo info;
  const HeightField h = read_height_memory(fixture("rgb8.png"), "rgb8.png", channel("Y"), &info);
  EXPECT_EQ(info.channel, "Y");
  ASSERT_EQ(h.values.size(), 4u);
  EXPECT_NEAR(h.at(0, 0), 0.2126f, 1e-6);
  EXPECT_NEAR(h.at(1, 0), 0.7152f, 1e-6);
  EXPECT_NEAR(h.at(0, 1), 0.0722f, 1e-6);
  EXPECT_NEAR(h.at(1, 1), luma(10 / 255.0f, 200 / 255.0f, 40 / 255.0f), 1e-6);
}

TEST(HeightReader, ExplicitChannelByNameOrIndex) {
  const Bytes png = fixture("rgb8.png");
  const std::vector<float> r = {1.0f, 0.0f, 0.0f, 10 / 255.0f};
  const std::vector<float> g = {0.0f, 1.0f, 0.0f, 200 / 255.0f};
  const std::vector<float> b = {0.0f, 0.0f, 1.0f, 40 / 255.0f};
  EXPECT_EQ(read_height_memory(png, "c.png", channel("R")).values, r);
  EXPECT_EQ(read_height_memory(png, "c.png", channel("G")).values, g);
  EXPECT_EQ(read_height_memory(png, "c.png", channel("B")).values, b);
  EXPECT_EQ(read_height_memory(png, "c.png", channel("0")).values, r);
  EXPECT_EQ(read_height_memory(png, "c.png", channel("2")).values, b);
}

TEST(HeightReader, MissingChannelIsUnsupported) {
  const Bytes rgb = fixture("rgb8.png");
  for (const char* c : {"A", "3", "height", "17"}) {
    const std::string msg = error_of([&] { read_height_memory(rgb, "rgb8.png", channel(c)); },
                                     ErrorCode::unsupported_image);
    EXPECT_NE(msg.find("rgb8.png"), std::string::npos) << msg;
  }
  const Bytes grey = fixture("gray8_srgb.png");
  EXPECT_EQ(read_height_memory(grey, "g.png", channel("Y")).values.size(), 8u);
  EXPECT_EQ(read_height_memory(grey, "g.png", channel("0")).values.size(), 8u);
  error_of([&] { read_height_memory(grey, "g.png", channel("R")); }, ErrorCode::unsupported_image);
  error_of([&] { read_height_memory(grey, "g.png", channel("1")); }, ErrorCode::unsupported_image);
}

TEST(HeightReader, RgbaKeepsColourAndAlphaAsStored) {
  const Bytes png = fixture("rgba8.png");
  // 200 would read as 100 if OIIO premultiplied by alpha 128/255; 30 as 0 under alpha 0.
  EXPECT_EQ(read_height_memory(png, "a.png", channel("R")).values,
            (std::vector<float>{200 / 255.0f, 30 / 255.0f}));
  EXPECT_EQ(read_height_memory(png, "a.png", channel("A")).values,
            (std::vector<float>{128 / 255.0f, 0.0f}));
  const HeightField h = read_height_memory(png, "a.png", channel("Y"));  // alpha plays no part
  EXPECT_NEAR(h.at(0, 0), luma(200 / 255.0f, 100 / 255.0f, 50 / 255.0f), 1e-6);
  EXPECT_NEAR(h.at(1, 0), luma(30 / 255.0f, 60 / 255.0f, 90 / 255.0f), 1e-6);
}

TEST(HeightReader, ManyChannelsNeedAnExplicitChoice) {
  const MapImage m = make_map(2, 1, {"R", "G", "B", "A", "Z"},
                              {0.1f, 0.2f, 0.3f, 1.0f, 7.0f, 0.4f, 0.5f, 0.6f, 1.0f, 8.0f});
  const Bytes exr = encode_map(m, as(FileFormat::exr, PixelType::float32));
  error_of([&] { read_height_memory(exr, "m.exr"); }, ErrorCode::unsupported_image);
  EXPECT_EQ(read_height_memory(exr, "m.exr", channel("Z")).values,
            (std::vector<float>{7.0f, 8.0f}));
}

// ---------------------------------------------------------------- errors

TEST(HeightReader, TruncatedImagesAreInvalid) {
  std::vector<float> v(64 * 64 * 3);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<float>((i * 7919) % 1000) / 999.0f;
  const MapImage m = make_map(64, 64, {"R", "G", "B"}, v);
  for (FileFormat f : {FileFormat::png16, FileFormat::tiff16, FileFormat::exr}) {
    const Bytes full = encode_map(m, as(f));
    const std::string name = std::string("cut") + file_extension(f);
    // Half the file (pixels missing) and just the signature (header missing).
    for (std::size_t keep : {full.size() / 2, full.size() - 16, std::size_t{8}}) {
      const std::string msg = error_of([&] { read_height_memory(truncated(full, keep), name); },
                                       ErrorCode::invalid_image);
      EXPECT_NE(msg.find(name), std::string::npos) << msg;
    }
  }
  // The 2.4.7 TIFF reader reports a short strip only in its error queue, not as a failure.
  const std::string tif = std::string("cut") + file_extension(FileFormat::tiff16);
  EXPECT_NE(
      error_of(
          [&] { read_height_memory(truncated(encode_map(m, as(FileFormat::tiff16)), 300), tif); },
          ErrorCode::invalid_image)
          .find("truncated"),
      std::string::npos);
}

TEST(HeightReader, RandomBytesAreInvalidNotUnsupported) {
  // invalid_image: no decoder recognises the bytes, whatever the name claims. unsupported_image
  // is kept for files we recognise but do not read (PSD, JPEG 2000, a missing channel), so the
  // user knows whether to fix the file or convert it.
  Bytes noise(4096);
  std::uint32_t s = 12345;
  for (std::byte& b : noise) {
    s = s * 1664525u + 1013904223u;
    b = static_cast<std::byte>(s >> 24);
  }
  for (const char* name : {"noise.png", "noise.exr", "noise.tif", "noise.bin", ""})
    error_of([&] { read_height_memory(noise, name); }, ErrorCode::invalid_image);

  Bytes psd = noise;
  const char magic[] = "8BPS";
  for (int i = 0; i < 4; ++i) psd[static_cast<std::size_t>(i)] = static_cast<std::byte>(magic[i]);
  error_of([&] { read_height_memory(psd, "layers.psd"); }, ErrorCode::unsupported_image);
}

// Every byte of a message is printable ASCII: nothing a terminal, a log line or a table would
// interpret, nor a byte a JSON encoder would refuse.
bool all_printable(const std::string& s) {
  return std::all_of(s.begin(), s.end(), [](char ch) {
    const auto c = static_cast<unsigned char>(ch);
    return c >= 0x20 && c <= 0x7e;
  });
}

TEST(HeightReader, CorruptChunkNamesAreQuotedAsPrintableText) {
  const std::string signature = "\x89PNG\r\n\x1a\n";
  auto png = [&](std::uint32_t length, const std::string& type) {
    std::vector<std::uint8_t> v(signature.begin(), signature.end());
    put_be32(v, length);
    v.insert(v.end(), type.begin(), type.end());
    v.resize(v.size() + 64, 0x1b);  // ESC bytes as the rest of the file
    Bytes out(v.size());
    for (std::size_t i = 0; i < v.size(); ++i) out[i] = static_cast<std::byte>(v[i]);
    return out;
  };
  // A chunk whose length is over 2^31 - 1, named by a byte >= 0x80, a letter, a control byte and
  // a backslash.
  const std::string bad_length =
      error_of([&] { read_height_memory(png(0xfff00000u, "\xffK\x1c\\"), "bad\x07.png"); },
               ErrorCode::invalid_image);
  EXPECT_TRUE(all_printable(bad_length)) << bad_length;
  EXPECT_EQ(bad_length, R"(bad\x07.png: corrupt: chunk '\xffK\x1c\' has an invalid length)");
  // A chunk longer than the file.
  const std::string too_long =
      error_of([&] { read_height_memory(png(4096, std::string("\x80\x01\x00\n", 4)), "t.png"); },
               ErrorCode::invalid_image);
  EXPECT_TRUE(all_printable(too_long)) << too_long;
  EXPECT_NE(too_long.find(R"(truncated: chunk '\x80\x01\x00\x0a' at byte 8 needs 4108 bytes)"),
            std::string::npos)
      << too_long;
}

TEST(HeightReader, PrintableKeepsAsciiAndEscapesEveryOtherByte) {
  EXPECT_EQ(printable("plain text: 'a' (1, 2) \\ ~"), "plain text: 'a' (1, 2) \\ ~");
  EXPECT_EQ(printable(std::string("\0\t\n\x7f\x80\xff", 6)), R"(\x00\x09\x0a\x7f\x80\xff)");
  EXPECT_EQ(printable("h\xc3\xb6he.png"), R"(h\xc3\xb6he.png)");  // UTF-8 too: ASCII out
  const std::string once = printable("\x1b[31mred");
  EXPECT_EQ(printable(once), once);  // a boundary may apply it again
}

TEST(HeightReader, ContentPicksTheDecoderNotTheName) {
  const Bytes png = fixture("gray8_srgb.png");
  const Bytes tif = encode_map(make_map(1, 1, {"Y"}, {1.0f}), as(FileFormat::tiff16));
  for (const char* name : {"h.exr", "h.tif", "upload", "upload.bin", ""}) {
    EXPECT_EQ(read_height_memory(png, name).values.size(), 8u) << name;
    EXPECT_EQ(read_height_memory(tif, name).values, (std::vector<float>{1.0f})) << name;
  }
}

// A GIF signature with nothing of a GIF after it once escaped the reader as std::length_error from
// inside OpenImageIO (a 500 from the daemon, found by fuzz_http).
TEST(HeightReader, TruncatedGifIsAnInvalidImage) {
  const std::string text = "GIF89a not really";
  Bytes gif(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) gif[i] = static_cast<std::byte>(text[i]);
  for (const char* name : {"x.png", "x.gif", ""})
    error_of([&] { read_height_memory(gif, name); }, ErrorCode::invalid_image);
  error_of([&] { decode_map(gif, "x.gif"); }, ErrorCode::invalid_image);
}

TEST(HeightReader, EmptyAndZeroSizeAreInvalid) {
  EXPECT_NE(error_of([] { read_height_memory({}, "empty.png"); }, ErrorCode::invalid_image)
                .find("empty.png"),
            std::string::npos);
  error_of([] { read_height_memory(png_claiming(0, 4), "zero.png"); }, ErrorCode::invalid_image);
  error_of([] { read_height_memory(png_claiming(4, 0), "zero.png"); }, ErrorCode::invalid_image);
}

TEST(HeightReader, NonFiniteNamesTheFirstBadTexel) {
  // The first bad texel in row-major order is named, whatever its kind.
  std::vector<float> v(4 * 3, 0.5f);
  v[1 * 4 + 2] = kNaN;  // (2, 1)
  v[2 * 4 + 0] = kInf;  // (0, 2)
  const Bytes exr = encode_map(make_map(4, 3, {"Y"}, v), as(FileFormat::exr, PixelType::float32));
  std::string msg = error_of([&] { read_height_memory(exr, "nan.exr"); }, ErrorCode::non_finite);
  EXPECT_NE(msg.find("(2, 1)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("NaN"), std::string::npos) << msg;
  EXPECT_NE(msg.find("nan.exr"), std::string::npos) << msg;

  v[1 * 4 + 2] = 0.5f;
  v[0 * 4 + 3] = -kInf;  // (3, 0) is now first
  const Bytes half = encode_map(make_map(4, 3, {"Y"}, v), as(FileFormat::exr, PixelType::half));
  msg = error_of([&] { read_height_memory(half, "inf.exr"); }, ErrorCode::non_finite);
  EXPECT_NE(msg.find("(3, 0)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("Inf"), std::string::npos) << msg;
}

TEST(HeightReader, NonFiniteInOneColourChannelIsCaughtByLuminance) {
  std::vector<float> v(3 * 2 * 3, 0.25f);
  v[(1 * 3 + 1) * 3 + 1] = kNaN;  // G of (1, 1)
  const Bytes exr =
      encode_map(make_map(3, 2, {"R", "G", "B"}, v), as(FileFormat::exr, PixelType::float32));
  const std::string msg =
      error_of([&] { read_height_memory(exr, "rgb.exr", channel("Y")); }, ErrorCode::non_finite);
  EXPECT_NE(msg.find("(1, 1)"), std::string::npos) << msg;
  // The R channel alone is clean.
  EXPECT_EQ(read_height_memory(exr, "rgb.exr", channel("R")).values.size(), 6u);
}

TEST(HeightReader, HugeHeaderIsRejectedBeforeDecoding) {
  // These files hold no pixel data: a reader that tried to decode would report invalid_image
  // (or allocate 10 GB) instead.
  std::string msg = error_of([] { read_height_memory(png_claiming(100000, 100000), "big.png"); },
                             ErrorCode::image_too_large);
  EXPECT_NE(msg.find("100000 x 100000"), std::string::npos) << msg;
  // Each side within max_dimension, the product over max_pixels (2^28).
  error_of([] { read_height_memory(png_claiming(20000, 20000), "big.png"); },
           ErrorCode::image_too_large);
  // A small header of the same kind gets past the size check and only then fails to decode,
  // so the image_too_large above came from the header alone.
  error_of([] { read_height_memory(png_claiming(300, 300), "small.png"); },
           ErrorCode::invalid_image);
  ReadOptions tight;
  tight.max_pixels = 300 * 300 - 1;
  error_of([&] { read_height_memory(png_claiming(300, 300), "small.png", tight); },
           ErrorCode::image_too_large);
}

TEST(HeightReader, LimitsFromOptions) {
  const Bytes png = fixture("gray8_srgb.png");  // 4 x 2
  ReadOptions o;
  o.max_pixels = 8;
  EXPECT_EQ(read_height_memory(png, "g.png", o).values.size(), 8u);
  o.max_pixels = 7;
  error_of([&] { read_height_memory(png, "g.png", o); }, ErrorCode::image_too_large);
  o = {};
  o.max_dimension = 4;
  EXPECT_EQ(read_height_memory(png, "g.png", o).values.size(), 8u);
  o.max_dimension = 3;
  error_of([&] { read_height_memory(png, "g.png", o); }, ErrorCode::image_too_large);
}

TEST(HeightReader, MissingFileOrFolderIsIo) {
  const std::string missing = (data_dir() / "no-such-height.png").string();
  EXPECT_NE(error_of([&] { read_height_file(missing); }, ErrorCode::io).find(missing),
            std::string::npos);
  error_of([] { read_height_file(data_dir().string()); }, ErrorCode::io);
}

TEST(HeightReader, ConcurrentReadsKeepTheirOwnResultsAndErrors) {
  // OIIO error messages are per thread and per ImageInput: a failing read on one thread must
  // never surface in, or take the message of, a read on another. The truncated EXR fails while
  // decoding pixels, with an OIIO message that quotes the name it was given.
  const Bytes good = fixture("gray8_srgb.png");
  const Bytes full = encode_map(make_map(32, 32, {"Y"}, std::vector<float>(1024, 0.5f)),
                                as(FileFormat::exr, PixelType::float32));
  const Bytes bad = truncated(full, full.size() - 16);
  const std::vector<float> want = read_height_memory(good, "g.png").values;
  std::vector<int> failures(4, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < 25; ++i) {
        const std::string name = "t" + std::to_string(t) + "-" + std::to_string(i) + "x";
        const bool ok_case = (i + t) % 2 == 0;
        try {
          if (ok_case) {
            if (read_height_memory(good, name + ".png").values != want) ++failures[t];
          } else {
            read_height_memory(bad, name + ".exr");
            ++failures[t];
          }
        } catch (const Error& e) {
          std::string msg = e.what();
          const bool own_prefix = msg.rfind(name + ".exr:", 0) == 0;
          for (std::size_t at; (at = msg.find(name)) != std::string::npos;)
            msg.erase(at, name.size());
          // Any other "tN-M" left in the message came from another thread's read.
          static const std::regex other_name("t[0-9]+-[0-9]+");
          if (ok_case || e.code() != ErrorCode::invalid_image || !own_prefix ||
              std::regex_search(msg, other_name))
            ++failures[t];
        }
      }
    });
  }
  for (std::thread& th : threads) th.join();
  EXPECT_EQ(failures, (std::vector<int>(4, 0)));
}

// ---------------------------------------------------------------- provenance of the files

// A 16-bit PNG says its values are linear (gAMA 1.0: OIIO 2.4 reads an untagged PNG as sRGB);
// no file carries a time stamp or an empty capDate, so equal maps stay equal bytes.
TEST(MapWriter, PngSaysLinearAndNoFileHasADate) {
  const MapImage m = make_map(2, 1, {"Y"}, {0.25f, 0.75f});
  const Bytes png = encode_map(m, as(FileFormat::png16));
  EXPECT_EQ(decode_map(png, "m.png").attributes.at("oiio:ColorSpace"), "Linear");
  const std::string bytes(reinterpret_cast<const char*>(png.data()), png.size());
  EXPECT_NE(bytes.find("gAMA"), std::string::npos);
  EXPECT_EQ(bytes.find("sRGB"), std::string::npos);
  for (FileFormat f : {FileFormat::exr, FileFormat::png16, FileFormat::tiff16}) {
    const Bytes b = encode_map(m, as(f));
    const MapImage back = decode_map(b, std::string("m") + file_extension(f));
    EXPECT_EQ(back.attributes.count("DateTime"), 0u) << file_extension(f);
    const std::string raw(reinterpret_cast<const char*>(b.data()), b.size());
    EXPECT_EQ(raw.find("capDate"), std::string::npos) << file_extension(f);
    EXPECT_EQ(encode_map(m, as(f)), b) << file_extension(f);
  }
}

}  // namespace
}  // namespace hbake::io
