// A baked map as a file: the spec's format (EXR, PNG16, TIFF16; half or float; offset encoding),
// the map table's value encoding (maps.hpp to_file_values) and the header that lets a bake be
// reproduced from its output alone. The one path from a MapImage to bytes, used by the one-shot
// bake, the service's jobs and the service's download conversion alike.
#pragma once

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "bake/maps.hpp"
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

// Encodes one baked map (values as the engine produced them) for `spec`. `device` labels the
// header ("pocl:0 (name)").
EncodedFile encode_map_file(const MapImage& baked, const BakeSpec& spec, const std::string& device);

// A stored map file re-encoded in another format: decoded, its values restored through the map
// table (offset and scaled encodings undone), then encoded as encode_map_file would for the job's
// spec with format.file = target. Error(invalid_image) for a file that is not such a map.
EncodedFile convert_map_file(std::span<const std::byte> stored, const std::string& stored_name,
                             MapKind kind, BakeSpec spec, io::FileFormat target);

}  // namespace hbake
