// A baked map as a file: the spec's format (EXR, PNG16, TIFF16; half or float; offset encoding),
// the map table's value encoding (maps.hpp to_file_values) and the header that lets a bake be
// reproduced from its output alone. The one path from a MapImage to bytes, used by the one-shot
// bake, the service's jobs and the service's download conversion alike.
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "bake/maps.hpp"
#include "bake/render.hpp"
#include "bake/spec.hpp"

namespace hbake {

struct EncodedFile {
  std::string map;   // "ao"
  std::string file;  // "ao.exr"
  std::vector<std::byte> bytes;
  std::string sha256;
};

// The file name of a map in a format: "ao.exr", "ao.png", "ao.tif".
std::string map_file_name(const MapDescriptor& map, io::FileFormat format);
// The format a file name's extension names (".exr", ".png", ".tif"), if any.
std::optional<io::FileFormat> format_of_file(const std::string& file);
// The HTTP content type of a format.
const char* content_type(io::FileFormat format);

// The EXR compression a map is written with: `requested` (spec format.compression) unless it is
// "auto", then by the map's channel count.
std::string exr_compression(const std::string& requested, int channels);

// Where a file came from, written into its header beside the spec and version: the job
// (hbake:job, service bakes only), the input's file name (hbake:input), SHA-256
// (hbake:input_sha256) and the channel its heights were read from (hbake:input_channel). An
// empty field is left out of the header, never written empty.
struct Provenance {
  std::string job_id;
  std::string input_filename;
  std::string input_sha256;
  std::string input_channel;
};

// The header every output carries (maps and the preview): hbake:version, hbake:spec (the
// normalised spec), hbake:device (when not empty) and the provenance's non-empty fields.
void add_provenance(MapImage& m, const BakeSpec& spec, const Provenance& provenance,
                    const std::string& device = "");

// Encodes one baked map (values as the engine produced them) for `spec`. `device` labels the
// header ("pocl:0 (name)"). Attributes only where they mean something: hbake:normal_y on the
// maps normal_y changes (the vector maps and rnm), hbake:encoding on maps with signed values.
EncodedFile encode_map_file(const MapImage& baked, const BakeSpec& spec, const std::string& device,
                            const Provenance& provenance = {});

// A stored map file re-encoded in another format: decoded, its values restored through the map
// table (offset and scaled encodings undone), then encoded as encode_map_file would for the job's
// spec with format.file = target, with the stored file's device and provenance. Error(invalid_image) for a file that is not such a map.
EncodedFile convert_map_file(std::span<const std::byte> stored, const std::string& stored_name,
                             MapKind kind, BakeSpec spec, io::FileFormat target);

// A baked map read back from its file (EXR, PNG16, TIFF16, as encode_map_file wrote it): the
// values as baked (from_file_values), in the +Y frame whatever the file's hbake:normal_y (vector
// maps' y negated back for "-Y"), the header kept in attributes. Error(invalid_image) for a file
// that is not such a map, Error(io) when it cannot be read.
MapImage read_map_file(const std::filesystem::path& path, MapKind kind);

// The maps a method's render reads (METHOD 5): normal; bent_normal and ao; rnm; shadowed_normal;
// none for ground_truth (it reads the height field).
std::vector<MapKind> render_inputs(render::Method method);

// The lit render (render::shade, METHOD 5) of the maps a bake wrote into `dir` (DIR/<map>.exr,
// .png or .tif, as read_map_file reads them) under a distant light at that elevation and azimuth
// (degrees, tangent frame): one channel "Y", row-major, the method and light in its attributes.
// Error(io, field "maps") naming a missing map; Error(invalid_spec) for ground_truth or a light
// outside elevation 0-90.
MapImage render_map_files(const std::filesystem::path& dir, render::Method method,
                          double elevation_deg, double azimuth_deg);

// The ground truth (render::ground_truth: exact reference horizons, double precision) of a height
// field under that light, for the borders, depth and search radius of `spec`: one channel "Y",
// row-major, attributes as render_map_files. Costs a reference horizon per texel (CPU).
// `reach_widths` > 0 bounds an unlimited search to that many map widths (a flat row of a wrapped
// map under a grazing light is walked that far, not the reference's 64); occluders farther than
// two widths subtend at most depth / 2 radians.
MapImage render_ground_truth(const HeightField& field, const BakeSpec& spec, double elevation_deg,
                             double azimuth_deg, double reach_widths = 0.0);

// The CPU reference's options for a spec's borders, depth, directions and search radius (a
// fraction of the width, hence `width`).
reference::Options reference_options(const BakeSpec& spec, int width);

}  // namespace hbake
