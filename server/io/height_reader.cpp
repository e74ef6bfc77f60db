#include "io/height_reader.hpp"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <string_view>
#include <system_error>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/error.hpp"
#include "io/height_channels.hpp"
#include "io/map_writer.hpp"

namespace hbake::io {

namespace {

namespace fs = OIIO::Filesystem;

// More channels than this is a corrupt or hostile header for a height or map image.
constexpr int kMaxChannels = 256;
// Worst case OIIO might hold per pixel while decoding (4 float channels): used to size OIIO's
// own "limits:imagesize_MB" so that our header check, with its precise error code, fires first.
constexpr std::int64_t kBytesPerPixelBudget = 16;
// Rows are decoded in batches of about this many bytes, so a 16k x 16k RGB float upload costs
// the output plus a few MiB instead of a full-resolution float copy of every channel.
constexpr std::size_t kChunkBytes = std::size_t{8} << 20;

struct Format {
  const char* oiio_name;   // ImageInput::format_name()
  const char* extension;   // handed to OIIO so that it picks this reader
  const char* extensions;  // comma-separated names that already select it
  bool supported;
};

constexpr Format kFormats[] = {
    {"png", "png", "png", true},
    {"openexr", "exr", "exr,sxr,mxr", true},
    {"tiff", "tif", "tif,tiff,tx", true},
    {"jpeg", "jpg", "jpg,jpe,jpeg,jif,jfif,jfi", true},
    {"bmp", "bmp", "bmp,dib", true},
    {"dpx", "dpx", "dpx", true},
    {"hdr", "hdr", "hdr,rgbe", true},
    {"pnm", "pnm", "ppm,pgm,pbm,pnm,pfm", true},
    {"gif", "gif", "gif", true},
    {"webp", "webp", "webp", true},
    {"targa", "tga", "tga,tpic", true},
    // Every reader above takes an IOProxy in 2.4.7 (supports("ioproxy")). These do not, or are
    // not height data; recognised so that the error says "unsupported", not "not an image".
    {"sgi", "sgi", "sgi,rgb,rgba,bw,int,inta", false},
    {"psd", "psd", "psd", false},
    {"dds", "dds", "dds", false},
    {"jpeg2000", "jp2", "jp2,j2k,j2c", false},
    {"heif", "heic", "heic,heif,avif", false},
};

const Format* format_named(std::string_view oiio_name) {
  for (const Format& f : kFormats) {
    if (oiio_name == f.oiio_name) return &f;
  }
  return nullptr;
}

bool has_prefix(std::span<const unsigned char> head, std::string_view magic, std::size_t at = 0) {
  if (head.size() < at + magic.size()) return false;
  return std::memcmp(head.data() + at, magic.data(), magic.size()) == 0;
}

std::string lower_extension(const std::string& name) {
  std::string ext = std::filesystem::path(name).extension().string();
  if (!ext.empty()) ext.erase(0, 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

bool extension_selects(const Format& f, const std::string& ext) {
  if (ext.empty()) return false;
  std::string_view list = f.extensions;
  while (!list.empty()) {
    const std::size_t comma = list.find(',');
    if (list.substr(0, comma) == ext) return true;
    if (comma == std::string_view::npos) break;
    list.remove_prefix(comma + 1);
  }
  return false;
}

// The content decides the decoder: OIIO 2.4 with an IOProxy does not reliably fall back to the
// right reader when the name's extension is wrong or unknown (TIFF bytes named ".png" fail, any
// name ending in an unknown extension fails), so we pick the reader from the magic bytes and
// use the name only for formats without magic (TGA).
const Format* sniff(std::span<const unsigned char> head, const std::string& name) {
  const auto fmt = [](const char* n) { return format_named(n); };
  if (has_prefix(head, "\x89PNG\r\n\x1a\n")) return fmt("png");
  if (has_prefix(head, "\x76\x2f\x31\x01")) return fmt("openexr");
  if (has_prefix(head, std::string_view("II*\0", 4)) ||
      has_prefix(head, std::string_view("MM\0*", 4)) ||
      has_prefix(head, std::string_view("II+\0", 4)) ||
      has_prefix(head, std::string_view("MM\0+", 4)))
    return fmt("tiff");
  if (has_prefix(head, "\xff\xd8\xff")) return fmt("jpeg");
  if (has_prefix(head, "BM")) return fmt("bmp");
  if (has_prefix(head, "SDPX") || has_prefix(head, "XPDS")) return fmt("dpx");
  if (has_prefix(head, "#?RADIANCE") || has_prefix(head, "#?RGBE")) return fmt("hdr");
  if (head.size() >= 3 && head[0] == 'P' && head[1] != '\0' &&
      std::strchr("123456fF", head[1]) != nullptr && std::isspace(head[2]))
    return fmt("pnm");
  if (has_prefix(head, "GIF87a") || has_prefix(head, "GIF89a")) return fmt("gif");
  if (has_prefix(head, "RIFF") && has_prefix(head, "WEBP", 8)) return fmt("webp");
  if (has_prefix(head, "\x01\xda")) return fmt("sgi");
  if (has_prefix(head, "8BPS")) return fmt("psd");
  if (has_prefix(head, "DDS ")) return fmt("dds");
  if (has_prefix(head, std::string_view("\0\0\0\x0cjP  ", 8)) ||
      has_prefix(head, "\xff\x4f\xff\x51"))
    return fmt("jpeg2000");
  if (has_prefix(head, "ftyp", 4)) return fmt("heif");
  const Format* tga = fmt("targa");
  if (extension_selects(*tga, lower_extension(name))) return tga;
  return nullptr;
}

// OIIO's own limits are process-wide attributes (in 2.4.7 only the TIFF reader honours
// "limits:imagesize_MB"; PNG and EXR ignore both). We only ever raise them, to at least what the
// caller's limits need, so concurrent readers with different limits never undercut each other.
void ensure_oiio_limits(std::int64_t max_pixels) {
  static std::mutex mutex;
  static std::int64_t current_mb = 0;
  const std::int64_t pixels = std::clamp<std::int64_t>(max_pixels, 1, std::int64_t{1} << 40);
  const std::int64_t wanted_mb = std::min<std::int64_t>(
      (pixels * kBytesPerPixelBudget + (1 << 20) - 1) >> 20, std::numeric_limits<int>::max());
  std::lock_guard lock(mutex);
  if (current_mb == 0) OIIO::attribute("limits:channels", kMaxChannels);
  if (wanted_mb > current_mb) {
    current_mb = wanted_mb;
    OIIO::attribute("limits:imagesize_MB", static_cast<int>(current_mb));
  }
}

std::string oiio_message(OIIO::ImageInput* in) {
  std::string msg = in != nullptr ? in->geterror() : std::string();
  const std::string global = OIIO::geterror();
  if (!global.empty()) msg += msg.empty() ? global : "; " + global;
  if (msg.empty()) msg = "no detail from OpenImageIO";
  std::replace(msg.begin(), msg.end(), '\n', ' ');
  return msg;
}

[[noreturn]] void fail(ErrorCode code, const std::string& name, const std::string& what) {
  throw Error(code, printable(name + ": " + what));  // decoders quote the input's bytes
}

// Walks the PNG chunk list (lengths only, no CRCs) and says where the data ends early. A
// truncated PNG must not reach OIIO 2.4.7: its read callback reports the short read with
// png_error(), whose longjmp skips C++ destructors and leaks the message (about 30 bytes per
// upload, flagged by LeakSanitizer); it also earns a clearer message.
std::string png_truncation(fs::IOProxy& proxy) {
  const std::uint64_t size = proxy.size();
  std::uint64_t pos = 8;  // after the signature
  while (true) {
    unsigned char head[8];
    if (pos + 8 > size || proxy.pread(head, 8, static_cast<std::int64_t>(pos)) != 8)
      return "truncated: the file ends at byte " + std::to_string(size) + " without an IEND chunk";
    const std::uint64_t length = (std::uint64_t{head[0]} << 24) | (std::uint64_t{head[1]} << 16) |
                                 (std::uint64_t{head[2]} << 8) | std::uint64_t{head[3]};
    const std::string type(reinterpret_cast<const char*>(head + 4), 4);
    if (length > 0x7fffffffu) return "corrupt: chunk '" + type + "' has an invalid length";
    if (pos + 12 + length > size)
      return "truncated: chunk '" + type + "' at byte " + std::to_string(pos) + " needs " +
             std::to_string(12 + length) + " bytes, the file has " + std::to_string(size - pos);
    if (type == "IEND") return {};
    pos += 12 + length;
  }
}

struct OpenImage {
  OIIO::ImageInput::unique_ptr in;
  OIIO::ImageSpec spec;
};

// Opens the first subimage through `proxy` and validates the header against the limits.
OpenImage open_image(fs::IOProxy& proxy, const std::string& name, std::int64_t max_pixels,
                     int max_dimension) {
  (void)OIIO::geterror();  // a stale message on this thread must not leak into ours
  if (proxy.size() == 0) fail(ErrorCode::invalid_image, name, "empty image data");
  ensure_oiio_limits(max_pixels);

  unsigned char head_buf[16] = {};
  const std::size_t got = proxy.pread(head_buf, sizeof head_buf, 0);
  const Format* format = sniff(std::span<const unsigned char>(head_buf, got), name);
  if (format == nullptr) fail(ErrorCode::invalid_image, name, "not a recognised image format");
  if (!format->supported)
    fail(ErrorCode::unsupported_image, name,
         std::string("image format '") + format->oiio_name + "' is not supported");
  if (format->oiio_name == std::string_view("png")) {
    if (const std::string why = png_truncation(proxy); !why.empty())
      fail(ErrorCode::invalid_image, name, why);
  }

  // The name only steers OIIO to the sniffed reader; it never touches the file system because
  // the proxy travels in the config (2.4.7 ignores open()'s ioproxy argument once a config is
  // given).
  std::string oiio_name = name.empty() ? std::string("memory") : name;
  if (!extension_selects(*format, lower_extension(oiio_name)))
    oiio_name += std::string(".") + format->extension;

  OIIO::ImageSpec config;
  fs::IOProxy* proxy_ptr = &proxy;
  config.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &proxy_ptr);
  // Height and map data are not colour: keep RGBA as stored (OIIO premultiplies by default).
  config.attribute("oiio:UnassociatedAlpha", 1);

  OpenImage img;
  img.in = OIIO::ImageInput::open(oiio_name, &config);
  if (!img.in) {
    const std::string msg = oiio_message(nullptr);
    // TIFF checks OIIO's global limits while opening: still a size problem, not a bad file.
    const bool limit_hit = msg.find("limits:") != std::string::npos;
    fail(limit_hit ? ErrorCode::image_too_large : ErrorCode::invalid_image, name,
         "cannot decode: " + msg);
  }
  if (img.in->format_name() != std::string_view(format->oiio_name))
    fail(ErrorCode::invalid_image, name,
         std::string("content looks like '") + format->oiio_name +
             "' but OpenImageIO read it as '" + img.in->format_name() + "'");
  img.spec = img.in->spec();
  // Warnings raised while parsing the header (ignored TIFF tags) are not read failures.
  (void)img.in->geterror();

  const OIIO::ImageSpec& s = img.spec;
  if (s.width <= 0 || s.height <= 0)
    fail(ErrorCode::invalid_image, name,
         "zero-size image (" + std::to_string(s.width) + " x " + std::to_string(s.height) + ")");
  if (s.nchannels <= 0) fail(ErrorCode::invalid_image, name, "image has no channels");
  if (s.deep) fail(ErrorCode::unsupported_image, name, "deep images are not supported");
  if (s.depth > 1) fail(ErrorCode::unsupported_image, name, "volume images are not supported");
  const std::int64_t pixels = std::int64_t{s.width} * std::int64_t{s.height};
  if (s.width > max_dimension || s.height > max_dimension || pixels > max_pixels)
    fail(ErrorCode::image_too_large, name,
         std::to_string(s.width) + " x " + std::to_string(s.height) + " is over the limit (" +
             std::to_string(max_dimension) + " per side, " + std::to_string(max_pixels) +
             " pixels)");
  if (s.nchannels > kMaxChannels)
    fail(ErrorCode::image_too_large, name,
         std::to_string(s.nchannels) + " channels is over the limit of " +
             std::to_string(kMaxChannels));
  return img;
}

// How stored samples become floats: unsigned integers are normalised here (v / (2^bits - 1),
// exactly, where OIIO would multiply by a rounded reciprocal); everything else OIIO converts.
OIIO::TypeDesc read_type(const OIIO::ImageSpec& s, int chbegin, int chend) {
  OIIO::TypeDesc t = s.format;
  if (!s.channelformats.empty()) {
    t = s.channelformats[static_cast<std::size_t>(chbegin)];
    for (int c = chbegin; c < chend; ++c)
      if (s.channelformats[static_cast<std::size_t>(c)] != t) return OIIO::TypeFloat;
  }
  if (t == OIIO::TypeUInt8 || t == OIIO::TypeUInt16 || t == OIIO::TypeUInt32) return t;
  return OIIO::TypeFloat;
}

// Decodes channels [chbegin, chend) of every row, top to bottom, in batches and hands each
// batch to `sink(count, values)` as `count` interleaved floats.
template <typename Sink>
void read_rows(OpenImage& img, const std::string& name, int chbegin, int chend, Sink&& sink) {
  const OIIO::ImageSpec& s = img.spec;
  const int nch = chend - chbegin;
  const OIIO::TypeDesc type = read_type(s, chbegin, chend);
  const std::size_t row_values = static_cast<std::size_t>(s.width) * static_cast<std::size_t>(nch);
  const std::size_t row_bytes = row_values * std::max<std::size_t>(type.size(), sizeof(float));
  int batch = static_cast<int>(std::clamp<std::size_t>(kChunkBytes / row_bytes, 1, 1 << 20));
  batch = std::min(batch, s.height);
  const bool tiled = s.tile_width > 0;
  if (tiled) {
    // read_tiles wants tile-aligned row ranges (except at the image edge).
    const int th = std::max(s.tile_height, 1);
    batch = std::min(s.height, ((batch + th - 1) / th) * th);
  }

  // Float storage for every type, so the float case needs no copy and no aliasing tricks.
  const std::size_t batch_values = row_values * static_cast<std::size_t>(batch);
  std::vector<float> raw((batch_values * type.size() + sizeof(float) - 1) / sizeof(float));
  std::vector<float> values(type == OIIO::TypeFloat ? 0 : batch_values);
  const auto* bytes = reinterpret_cast<const unsigned char*>(raw.data());
  for (int y0 = 0; y0 < s.height; y0 += batch) {
    const int rows = std::min(batch, s.height - y0);
    bool ok = false;
    if (tiled) {
      ok = img.in->read_tiles(0, 0, s.x, s.x + s.width, s.y + y0, s.y + y0 + rows, s.z, s.z + 1,
                              chbegin, chend, type, raw.data());
    } else {
      ok = img.in->read_scanlines(0, 0, s.y + y0, s.y + y0 + rows, s.z, chbegin, chend, type,
                                  raw.data());
    }
    // Truncated TIFF strips come back as "success" with the failure only in the error queue.
    if (!ok || img.in->has_error())
      fail(ErrorCode::invalid_image, name,
           "cannot decode pixels (truncated or corrupt): " + oiio_message(img.in.get()));

    const std::size_t n = row_values * static_cast<std::size_t>(rows);
    const float* out = nullptr;
    if (type == OIIO::TypeFloat) {
      out = raw.data();
    } else if (type == OIIO::TypeUInt8) {
      for (std::size_t i = 0; i < n; ++i) values[i] = static_cast<float>(bytes[i]) / 255.0f;
      out = values.data();
    } else if (type == OIIO::TypeUInt16) {
      for (std::size_t i = 0; i < n; ++i) {
        std::uint16_t v;
        std::memcpy(&v, bytes + 2 * i, 2);
        values[i] = static_cast<float>(v) / 65535.0f;
      }
      out = values.data();
    } else {
      for (std::size_t i = 0; i < n; ++i) {
        std::uint32_t v;
        std::memcpy(&v, bytes + 4 * i, 4);
        values[i] = static_cast<float>(static_cast<double>(v) / 4294967295.0);
      }
      out = values.data();
    }
    sink(n, out);
  }
}

[[noreturn]] void fail_non_finite(const std::string& name, float v, std::size_t index, int width) {
  const auto x = index % static_cast<std::size_t>(width);
  const auto y = index / static_cast<std::size_t>(width);
  fail(ErrorCode::non_finite, name,
       std::string(std::isnan(v) ? "NaN" : "Inf") + " height at texel (" + std::to_string(x) +
           ", " + std::to_string(y) + ")");
}

// OpenImageIO's readers may throw the standard library's exceptions on hostile bytes (a GIF
// header that is not one: std::length_error from inside the plugin); those are bad images too.
template <class F>
auto decoding(const std::string& name, F f) {
  try {
    return f();
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    fail(ErrorCode::invalid_image, name, std::string("could not be decoded (") + e.what() + ")");
  }
}

using detail::AgreementCheck;
using detail::channel_label;
using detail::ChannelChoice;
using detail::choose_channel;
using detail::Pick;

HeightField decode_height_unguarded(fs::IOProxy& proxy, const std::string& name,
                                    const ReadOptions& options, HeightInfo* info) {
  OpenImage img = open_image(proxy, name, options.max_pixels, options.max_dimension);
  const OIIO::ImageSpec& s = img.spec;
  const ChannelChoice choice = choose_channel(s, options.channel, name);
  if (options.check_size) options.check_size(s.width, s.height);

  HeightField field;
  field.width = s.width;
  field.height = s.height;
  // Grow batch by batch: a header that lies about its size fails on the first batch without
  // the whole output having been touched (reserve only maps address space).
  field.values.reserve(static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height));
  const auto check_from = [&](std::size_t first) {
    for (std::size_t i = first; i < field.values.size(); ++i)
      if (!std::isfinite(field.values[i])) fail_non_finite(name, field.values[i], i, s.width);
  };

  if (choice.pick == Pick::single) {
    read_rows(img, name, choice.channel, choice.channel + 1, [&](std::size_t n, const float* v) {
      const std::size_t first = field.values.size();
      field.values.insert(field.values.end(), v, v + n);
      check_from(first);
    });
  } else if (choice.pick == Pick::agreeing) {
    AgreementCheck agree(s, name);
    const auto nch = static_cast<std::size_t>(s.nchannels);
    read_rows(img, name, 0, s.nchannels, [&](std::size_t n, const float* v) {
      const std::size_t first = field.values.size();
      for (std::size_t i = 0; i < n; i += nch) field.values.push_back(v[i]);
      check_from(first);
      agree.check(v, n / nch, first);
    });
  } else {
    read_rows(img, name, 0, 3, [&](std::size_t n, const float* v) {  // alpha plays no part
      const std::size_t first = field.values.size();
      for (std::size_t i = 0; i < n; i += 3)  // Rec.709 luma weights
        field.values.push_back(0.2126f * v[i] + 0.7152f * v[i + 1] + 0.0722f * v[i + 2]);
      check_from(first);
    });
  }
  img.in->close();
  if (info != nullptr) {
    info->channel = choice.pick == Pick::luminance ? "Y" : channel_label(s, choice.channel);
    info->warnings = height_warnings(field);
  }
  return field;
}

HeightField decode_height(fs::IOProxy& proxy, const std::string& name, const ReadOptions& options,
                          HeightInfo* info) {
  return decoding(name, [&] { return decode_height_unguarded(proxy, name, options, info); });
}

MapImage decode_map_unguarded(fs::IOProxy& proxy, const std::string& name_hint) {
  const ReadOptions limits;
  OpenImage img = open_image(proxy, name_hint, limits.max_pixels, limits.max_dimension);
  const OIIO::ImageSpec& s = img.spec;

  MapImage map;
  map.name = std::filesystem::path(name_hint).stem().string();
  map.width = s.width;
  map.height = s.height;
  map.channel_names = s.channelnames;
  const std::size_t row = static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.nchannels);
  map.pixels.reserve(row * static_cast<std::size_t>(s.height));
  read_rows(img, name_hint, 0, s.nchannels,
            [&](std::size_t n, const float* v) { map.pixels.insert(map.pixels.end(), v, v + n); });
  img.in->close();
  for (const OIIO::ParamValue& p : s.extra_attribs) {
    if (p.type() == OIIO::TypeString) map.attributes[p.name().string()] = p.get_string();
  }
  return map;
}

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

}  // namespace

std::vector<std::string> height_warnings(const HeightField& field) {
  std::vector<std::string> out;
  if (field.width < 4 || field.height < 4)
    out.push_back("the image is " + std::to_string(field.width) + " x " +
                  std::to_string(field.height) +
                  " texels, smaller than 4 x 4: its normals and horizons come from too few texels "
                  "to mean much");
  if (!field.values.empty() && std::all_of(field.values.begin(), field.values.end(),
                                           [&](float v) { return v == field.values.front(); })) {
    char value[32];
    std::snprintf(value, sizeof value, "%g", static_cast<double>(field.values.front()));
    out.push_back(std::string("every height is ") + value +
                  ": the surface is flat and every map comes out constant");
  }
  return out;
}

HeightField read_height_file(const std::string& path, const ReadOptions& options,
                             HeightInfo* info) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    fail(ErrorCode::io, path, "cannot open: is a directory");
  std::unique_ptr<std::FILE, FileCloser> file(std::fopen(path.c_str(), "rb"));
  if (!file) {
    // error_code::message is thread-safe where strerror is not.
    fail(ErrorCode::io, path,
         "cannot open: " + std::error_code(errno, std::generic_category()).message());
  }
  fs::IOFile proxy(file.get(), fs::IOProxy::Read);
  return decode_height(proxy, path, options, info);
}

HeightField read_height_memory(std::span<const std::byte> data, const std::string& name_hint,
                               const ReadOptions& options, HeightInfo* info) {
  fs::IOMemReader proxy(data.data(), data.size());
  return decode_height(proxy, name_hint, options, info);
}

// Lives here, next to the rest of the decoding, although map_writer.hpp declares it.
MapImage decode_map(std::span<const std::byte> data, const std::string& name_hint) {
  fs::IOMemReader proxy(data.data(), data.size());
  MapImage map = decoding(name_hint, [&] { return decode_map_unguarded(proxy, name_hint); });
  // TIFF: the attributes encode_map packed into ImageDescription as a JSON object.
  const auto desc = map.attributes.find("ImageDescription");
  if (desc != map.attributes.end()) {
    const nlohmann::json j = nlohmann::json::parse(desc->second, nullptr, false);
    if (j.is_object())
      for (const auto& [key, value] : j.items())
        if (value.is_string()) map.attributes[key] = value.get<std::string>();
  }
  return map;
}

}  // namespace hbake::io
