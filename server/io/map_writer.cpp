#include "io/map_writer.hpp"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cstdint>
#include <mutex>
#include <set>
#include <string_view>

#include <nlohmann/json.hpp>

#include "common/error.hpp"

namespace hbake::io {

namespace {

namespace fs = OIIO::Filesystem;

// OIIO picks the writer from this name only; the bytes go to the proxy. A path that can never
// be created (a file under /dev/null) makes a writer that ignored the proxy fail loudly instead
// of leaving a file in the working folder, as multi-part EXR does in 2.4.
std::string oiio_name(FileFormat format) {
  return std::string("/dev/null/hbake-memory") + file_extension(format);
}

const char* format_label(FileFormat format) {
  switch (format) {
    case FileFormat::exr:
      return "EXR";
    case FileFormat::png16:
      return "PNG16";
    case FileFormat::tiff16:
      return "TIFF16";
  }
  return "?";
}

void check_map(const MapImage& map) {
  const auto bad = [&](const std::string& why) {
    throw Error(ErrorCode::internal, "map '" + map.name + "': " + why);
  };
  if (map.width <= 0 || map.height <= 0) bad("zero size");
  if (map.channels() == 0) bad("no channels");
  const std::size_t want = static_cast<std::size_t>(map.width) *
                           static_cast<std::size_t>(map.height) *
                           static_cast<std::size_t>(map.channels());
  if (map.pixels.size() != want)
    bad(std::to_string(map.pixels.size()) + " values for " + std::to_string(map.width) + " x " +
        std::to_string(map.height) + " x " + std::to_string(map.channels()));
  // EXR keeps channels in a map keyed by name: a duplicate would silently lose data.
  std::set<std::string> seen;
  for (const std::string& c : map.channel_names) {
    if (c.empty()) bad("empty channel name");
    if (!seen.insert(c).second) bad("duplicate channel name '" + c + "'");
  }
}

// Quantises [0, 1] to uint16 here, so the rounding is ours and documented rather than whatever
// the writer's conversion does.
std::vector<std::uint16_t> to_uint16(const MapImage& map) {
  std::vector<std::uint16_t> out(map.pixels.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    float v = map.pixels[i];
    if (!(v > 0.0f)) v = 0.0f;  // also NaN
    if (v > 1.0f) v = 1.0f;
    out[i] = static_cast<std::uint16_t>(v * 65535.0f + 0.5f);
  }
  return out;
}

// What the file format cannot hold: signed values and more than 4 channels outside EXR, and a
// lossy EXR compression.
void check_encodable(const MapImage& map, const WriteOptions& options, const std::string& label) {
  const bool exr = options.format == FileFormat::exr;
  if (!exr && map.is_signed)
    throw Error(ErrorCode::internal,
                label + ": signed values; the map table's encoding (to_file_values) comes first");
  if (!exr && map.channels() > 4)
    throw Error(ErrorCode::invalid_spec,
                label + ": " + std::to_string(map.channels()) + " channels, at most 4 fit",
                "format");
  if (exr) {
    static constexpr std::string_view kLossless[] = {"none", "zip", "zips", "piz"};
    if (std::find(std::begin(kLossless), std::end(kLossless), options.compression) ==
        std::end(kLossless))
      throw Error(ErrorCode::invalid_spec,
                  label + ": compression '" + options.compression +
                      "' is not one of none, zip, zips, piz (lossless)",
                  "format.compression");
  }
}

// The file's header: pixel type, channels, the map's attributes and the encoding settings.
OIIO::ImageSpec file_spec(const MapImage& map, const WriteOptions& options) {
  const bool exr = options.format == FileFormat::exr;
  OIIO::TypeDesc file_type = OIIO::TypeUInt16;
  if (exr) file_type = options.pixel_type == PixelType::half ? OIIO::TypeHalf : OIIO::TypeFloat;
  OIIO::ImageSpec spec(map.width, map.height, map.channels(), file_type);
  spec.channelnames = map.channel_names;
  const auto alpha = std::find(map.channel_names.begin(), map.channel_names.end(), "A");
  spec.alpha_channel =
      alpha == map.channel_names.end() ? -1 : static_cast<int>(alpha - map.channel_names.begin());
  for (const auto& [key, value] : map.attributes) spec.attribute(key, value);
  // The settings below win over same-named map attributes: they define the encoding.
  if (exr) spec.attribute("compression", options.compression);
  if (options.format == FileFormat::tiff16) {
    spec.attribute("compression", "zip");
    // TIFF has no free-form attributes: they travel as one JSON object in ImageDescription
    // (decode_map unpacks it), so a TIFF map still says how its values are encoded.
    if (!map.attributes.empty()) {
      nlohmann::json j = nlohmann::json::object();
      for (const auto& [key, value] : map.attributes) j[key] = value;
      spec.attribute("ImageDescription",
                     j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
    }
  }
  // Stored values are data: no (un)premultiplication by alpha on the way out.
  spec.attribute("oiio:UnassociatedAlpha", 1);
  // PNG: a gAMA chunk of 1.0 (OIIO writes it for "Linear"), so readers do not take the values
  // for sRGB colour, which OIIO 2.4 assumes of an untagged PNG. EXR is linear by definition;
  // TIFF 2.4 writes no colour-space tag.
  if (options.format == FileFormat::png16 &&
      map.attributes.find("oiio:ColorSpace") == map.attributes.end())
    spec.attribute("oiio:ColorSpace", "Linear");
  // The EXR and TIFF writers stamp the current time when the spec has no DateTime, so equal
  // bakes would hash differently; a string "" is written as an empty capDate (EXR). A DateTime
  // that is not a string is one they neither stamp nor write (OIIO 2.4.7; the EXR writer notes
  // the type on its debug channel, which quiet_oiio_debug silences).
  if (options.format != FileFormat::png16 &&
      map.attributes.find("DateTime") == map.attributes.end()) {
    const int none = 0;
    spec.attribute("DateTime", OIIO::TypeInt, &none);
  }
  return spec;
}

// OIIO's debug channel prints to stderr in the Debian build; a daemon's log is not its place.
void quiet_oiio_debug() {
  static std::once_flag once;
  std::call_once(once, [] { OIIO::attribute("debug", 0); });
}

// The map's pixels written with `spec` by OIIO's writer, into memory.
std::vector<unsigned char> write_in_memory(const MapImage& map, const WriteOptions& options,
                                           const OIIO::ImageSpec& spec, const std::string& label) {
  const bool exr = options.format == FileFormat::exr;
  // Room for the uncompressed pixels up front: the proxy appends, and regrowing a 128 MiB
  // buffer copies it again each time.
  std::vector<unsigned char> buffer;
  buffer.reserve(map.pixels.size() * (exr && options.pixel_type == PixelType::float32 ? 4 : 2) +
                 (1 << 16));
  fs::IOVecOutput proxy(buffer);
  const std::string name = oiio_name(options.format);
  (void)OIIO::geterror();  // drop anything stale on this thread
  quiet_oiio_debug();
  auto out = OIIO::ImageOutput::create(name, &proxy);
  if (!out) throw Error(ErrorCode::io, label + ": no encoder: " + OIIO::geterror());

  bool ok = out->open(name, spec);
  if (ok) {
    if (exr) {
      ok = out->write_image(OIIO::TypeFloat, map.pixels.data());
    } else {
      const std::vector<std::uint16_t> quantised = to_uint16(map);
      ok = out->write_image(OIIO::TypeUInt16, quantised.data());
    }
  }
  // close() flushes the last strips/chunks and must run even after a failure.
  const bool closed = out->close();
  // Only the return values count: the 2.4.7 TIFF writer always queues a spurious "failed
  // TIFFWriteCustomDirectory() of the Exif data" although the file is complete.
  if (!ok || !closed) {
    std::string msg = out->geterror();
    const std::string global = OIIO::geterror();
    if (!global.empty()) msg += (msg.empty() ? "" : "; ") + global;
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    throw Error(ErrorCode::io, label + ": encoding failed: " + msg);
  }
  (void)out->geterror();
  return buffer;
}

}  // namespace

const char* file_extension(FileFormat format) {
  switch (format) {
    case FileFormat::exr:
      return ".exr";
    case FileFormat::png16:
      return ".png";
    case FileFormat::tiff16:
      return ".tif";
  }
  return ".bin";
}

std::vector<std::byte> encode_map(const MapImage& map, const WriteOptions& options) {
  check_map(map);
  const std::string label = std::string(format_label(options.format)) + " map '" + map.name + "'";
  check_encodable(map, options, label);
  const std::vector<unsigned char> buffer =
      write_in_memory(map, options, file_spec(map, options), label);

  std::vector<std::byte> bytes(buffer.size());
  std::transform(buffer.begin(), buffer.end(), bytes.begin(),
                 [](unsigned char c) { return static_cast<std::byte>(c); });
  return bytes;
}

}  // namespace hbake::io
