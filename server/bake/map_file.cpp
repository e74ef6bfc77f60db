#include "bake/map_file.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <numbers>
#include <utility>

#include "bake/render.hpp"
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

// "auto": the lossless compression that costs least time for its size, per map shape (bash
// bench/encode.sh, docs/encode-benchmarks.md, half at 2048²): with several channels PIZ encodes
// in 0.5-0.85x ZIP's time at 1.01-1.11x its bytes (normal, shadowed_normal, bent_normal, rnm,
// horizon); one channel (ao, curvature) compresses best with ZIP, faster there than PIZ too.
std::string exr_compression(const std::string& requested, int channels) {
  if (requested != "auto") return requested;
  return channels > 1 ? "piz" : "zip";
}

void add_provenance(MapImage& m, const BakeSpec& spec, const Provenance& provenance,
                    const std::string& device) {
  m.attributes["hbake:spec"] = spec.to_json().dump();
  m.attributes["hbake:version"] = HBAKE_VERSION;
  const auto put = [&m](const char* key, const std::string& value) {
    if (!value.empty()) m.attributes[key] = value;
  };
  put("hbake:device", device);
  put("hbake:job", provenance.job_id);
  put("hbake:input", provenance.input_filename);
  put("hbake:input_sha256", provenance.input_sha256);
  put("hbake:input_channel", provenance.input_channel);
}

EncodedFile encode_map_file(const MapImage& baked, const BakeSpec& spec, const std::string& device,
                            const Provenance& provenance) {
  const MapDescriptor* d = find_map(baked.name);
  if (!d) throw Error(ErrorCode::internal, "no map '" + baked.name + "' in the map table");
  const bool offset = spec.format.offset_encoding || spec.format.file != io::FileFormat::exr;
  MapImage m = to_file_values(baked, offset);
  m.attributes["hbake:map"] = d->name;
  add_provenance(m, spec, provenance, device);
  // normal_y flips the vector maps' y and mirrors the rnm basis (read_map_file undoes both).
  if (d->y_is_vector || d->kind == MapKind::rnm)
    m.attributes["hbake:normal_y"] = spec.format.normal_y_down ? "-Y" : "+Y";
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
  w.compression = exr_compression(spec.format.compression, m.channels());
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
  const auto stored_attribute = [&decoded](const char* key) {
    const auto it = decoded.attributes.find(key);
    return it == decoded.attributes.end() ? std::string() : it->second;
  };
  Provenance provenance;
  provenance.job_id = stored_attribute("hbake:job");
  provenance.input_filename = stored_attribute("hbake:input");
  provenance.input_sha256 = stored_attribute("hbake:input_sha256");
  provenance.input_channel = stored_attribute("hbake:input_channel");
  MapImage baked = from_file_values(decoded, kind);
  // Only the map's own channels and what encode_map_file writes anew are kept.
  baked.attributes.clear();
  spec.format.file = target;
  return encode_map_file(baked, spec, stored_attribute("hbake:device"), provenance);
}

MapImage read_map_file(const std::filesystem::path& path, MapKind kind) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorCode::io, "cannot read '" + path.string() + "'", "file");
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const auto* data = reinterpret_cast<const std::byte*>(text.data());
  const MapImage decoded = io::decode_map({data, text.size()}, path.filename().string());
  MapImage baked = from_file_values(decoded, kind);
  // The header as stored, less what described the file's encoding (now undone).
  for (const auto& [k, v] : decoded.attributes)
    if (k != "hbake:encoding") baked.attributes.emplace(k, v);
  const auto y = decoded.attributes.find("hbake:normal_y");
  if (y != decoded.attributes.end() && y->second == "-Y") {
    const auto n = static_cast<std::size_t>(baked.channels());
    if (map_info(kind).y_is_vector && n >= 2) {
      for (std::size_t i = 1; i < baked.pixels.size(); i += n) baked.pixels[i] = -baked.pixels[i];
    } else if (kind == MapKind::rnm && n == 3) {
      // -Y mirrors the rnm basis: the bake swaps weights 1 and 2 (finalize.cl); swap them back.
      for (std::size_t i = 0; i + 2 < baked.pixels.size(); i += n)
        std::swap(baked.pixels[i + 1], baked.pixels[i + 2]);
    }
  }
  return baked;
}

namespace {

void check_light(double elevation_deg, double azimuth_deg) {
  if (!(elevation_deg >= 0.0 && elevation_deg <= 90.0) || !std::isfinite(azimuth_deg))
    throw Error(ErrorCode::invalid_spec,
                "light: elevation must be 0-90 degrees and the azimuth a number", "light");
}

render::Vec3 light_of(double elevation_deg, double azimuth_deg) {
  const double deg = std::numbers::pi / 180.0;
  return render::light_direction(elevation_deg * deg, azimuth_deg * deg);
}

// A render as a one-channel map, the method and light in its header.
MapImage lit_image(std::vector<float> lit, int width, int height, render::Method method,
                   double elevation_deg, double azimuth_deg) {
  MapImage out;
  out.name = "lit";
  out.width = width;
  out.height = height;
  out.channel_names = {"Y"};
  out.pixels = std::move(lit);
  char light[64];
  std::snprintf(light, sizeof light, "%g %g", elevation_deg, azimuth_deg);
  out.attributes["hbake:render_method"] = render::method_name(method);
  out.attributes["hbake:light_elevation_azimuth_deg"] = light;
  return out;
}

}  // namespace

std::vector<MapKind> render_inputs(render::Method method) {
  switch (method) {
    case render::Method::classic_normal:
      return {MapKind::normal};
    case render::Method::shadowed_normal:
      return {MapKind::shadowed_normal};
    case render::Method::bent_normal:
      return {MapKind::bent_normal, MapKind::ao};
    case render::Method::rnm:
      return {MapKind::rnm};
    case render::Method::ground_truth:
      break;
  }
  return {};
}

reference::Options reference_options(const BakeSpec& spec, int width) {
  reference::Options opt;
  opt.borders = spec.borders;
  opt.depth = spec.depth;
  opt.directions = spec.horizon.directions;
  if (spec.horizon.max_distance) opt.max_distance = *spec.horizon.max_distance * width;
  return opt;
}

MapImage render_map_files(const std::filesystem::path& dir, render::Method method,
                          double elevation_deg, double azimuth_deg) {
  if (method == render::Method::ground_truth)
    throw Error(ErrorCode::invalid_spec, "method: ground_truth needs the height map, not maps",
                "method");
  check_light(elevation_deg, azimuth_deg);
  // The maps the method reads, each from the first of DIR/<map>.exr, .png, .tif that exists.
  std::vector<MapImage> maps;
  auto load = [&](MapKind kind) {
    const MapDescriptor& d = map_info(kind);
    for (io::FileFormat f : {io::FileFormat::exr, io::FileFormat::png16, io::FileFormat::tiff16}) {
      const std::filesystem::path p = dir / map_file_name(d, f);
      if (std::filesystem::exists(p)) {
        maps.push_back(read_map_file(p, kind));
        return;
      }
    }
    throw Error(ErrorCode::io,
                std::string("no ") + d.name + " map (.exr, .png or .tif) in '" + dir.string() +
                    "': the " + render::method_name(method) + " render reads it",
                "maps");
  };
  render::MethodMaps mm;
  std::vector<std::pair<MapKind, const MapImage**>> need;
  for (MapKind kind : render_inputs(method)) {
    const MapImage** slot = kind == MapKind::normal            ? &mm.normal
                            : kind == MapKind::shadowed_normal ? &mm.shadowed_normal
                            : kind == MapKind::bent_normal     ? &mm.bent_normal
                            : kind == MapKind::ao              ? &mm.ao
                                                               : &mm.rnm;
    need.emplace_back(kind, slot);
  }
  maps.reserve(need.size());
  for (const auto& [kind, slot] : need) load(kind);
  for (std::size_t i = 0; i < need.size(); ++i) {
    if (maps[i].width != maps[0].width || maps[i].height != maps[0].height)
      throw Error(ErrorCode::invalid_image,
                  std::string("the ") + map_info(need[i].first).name + " map in '" + dir.string() +
                      "' is not the size of the " + map_info(need[0].first).name + " map",
                  "maps");
    *need[i].second = &maps[i];
  }
  return lit_image(render::shade(method, mm, light_of(elevation_deg, azimuth_deg)),
                   maps.front().width, maps.front().height, method, elevation_deg, azimuth_deg);
}

MapImage render_ground_truth(const HeightField& field, const BakeSpec& spec, double elevation_deg,
                             double azimuth_deg, double reach_widths) {
  check_light(elevation_deg, azimuth_deg);
  reference::Options options = reference_options(spec, field.width);
  const double reach = reach_widths * std::max(field.width, field.height);
  if (reach > 0.0 && (!options.max_distance || *options.max_distance > reach))
    options.max_distance = reach;
  const reference::PreparedMap map(field, options);
  return lit_image(render::ground_truth(map, light_of(elevation_deg, azimuth_deg)), field.width,
                   field.height, render::Method::ground_truth, elevation_deg, azimuth_deg);
}

}  // namespace hbake
