#include "bake/map_file.hpp"

#include <cstdio>
#include <numbers>

#include "common/error.hpp"
#include "common/sha256.hpp"
#include "io/map_writer.hpp"

namespace hbake {

std::string map_file_name(const MapDescriptor& map, io::FileFormat format) {
  return std::string(map.name) + io::file_extension(format);
}

std::optional<io::FileFormat> format_of_file(const std::string& file) {
  for (io::FileFormat f : {io::FileFormat::exr, io::FileFormat::png16, io::FileFormat::tiff16})
    if (file.ends_with(io::file_extension(f))) return f;
  return std::nullopt;
}

const char* content_type(io::FileFormat format) {
  switch (format) {
    case io::FileFormat::exr:
      return "image/x-exr";
    case io::FileFormat::png16:
      return "image/png";
    case io::FileFormat::tiff16:
      return "image/tiff";
  }
  return "application/octet-stream";
}

EncodedFile encode_map_file(const MapImage& baked, const BakeSpec& spec,
                            const std::string& device) {
  const MapDescriptor* d = find_map(baked.name);
  if (!d) throw Error(ErrorCode::internal, "no map '" + baked.name + "' in the map table");
  const bool offset = spec.format.offset_encoding || spec.format.file != io::FileFormat::exr;
  MapImage m = to_file_values(baked, offset);
  m.attributes["hbake:map"] = d->name;
  m.attributes["hbake:spec"] = spec.to_json().dump();
  m.attributes["hbake:version"] = HBAKE_VERSION;
  m.attributes["hbake:normal_y"] = spec.format.normal_y_down ? "-Y" : "+Y";
  m.attributes["hbake:device"] = device;
  if (d->source == MapSource::horizons) {
    // Channel j looks toward azimuth 360 j / K degrees (the names sort in that order).
    std::string list;
    for (int j = 0; j < m.channels(); ++j) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%s%.6g", j ? "," : "", 360.0 * j / m.channels());
      list += buf;
    }
    m.attributes["hbake:horizon_azimuths"] = list;
    m.attributes["hbake:horizon_meaning"] =
        "channel hNN: sin(horizon elevation) toward the azimuth listed in hbake:horizon_azimuths "
        "(degrees, counter-clockwise from +x, +y up the image)";
  }
  if (d->source == MapSource::lights && spec.scene) {
    // Channel sNN: fixed light NN, its direction and disk.
    std::string list;
    for (const DirectionalLight* l : spec.scene->fixed_lights()) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "%s%.6g,%.6g,%.6g", list.empty() ? "" : ";",
                    l->elevation0 * 180.0 / std::numbers::pi,
                    l->azimuth0 * 180.0 / std::numbers::pi,
                    l->sun_radius * 180.0 / std::numbers::pi);
      list += buf;
    }
    m.attributes["hbake:shadow_lights"] = list;
    m.attributes["hbake:shadow_meaning"] =
        "channel sNN: the fraction of fixed light NN's disk above the horizon; hbake:shadow_lights "
        "lists elevation,azimuth,sun_radius per light (degrees, azimuth counter-clockwise from "
        "+x, +y up the image)";
  }
  io::WriteOptions w;
  w.format = spec.format.file;
  w.pixel_type = spec.format.type;
  w.compression = spec.format.compression;
  EncodedFile f;
  f.map = d->name;
  f.file = map_file_name(*d, spec.format.file);
  f.bytes = io::encode_map(m, w);
  f.sha256 = sha256_hex(f.bytes);
  return f;
}

EncodedFile convert_map_file(std::span<const std::byte> stored, const std::string& stored_name,
                             MapKind kind, BakeSpec spec, io::FileFormat target) {
  const MapImage decoded = io::decode_map(stored, stored_name);
  const auto device = decoded.attributes.find("hbake:device");
  MapImage baked = from_file_values(decoded, kind);
  // Only the map's own channels and what encode_map_file writes anew are kept.
  baked.attributes.clear();
  spec.format.file = target;
  return encode_map_file(baked, spec, device == decoded.attributes.end() ? "" : device->second);
}

}  // namespace hbake
