// A whole bake job without the service: read the height file, bake, encode every map, write
// DIR/<map>.<ext> and DIR/manifest.json atomically. The service's job runner uses the same
// encode_outputs/make_manifest so a one-shot bake and a service bake produce the same bytes.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bake/engine.hpp"
#include "bake/map_file.hpp"
#include "bake/spec.hpp"

namespace hbake {

// Applies the spec's format (EXR offset encoding, file type, compression) and attaches the
// header metadata (normalised spec, version, normal_y, encoding, device) to every map. With
// spec.preview, a last file preview.png (map "preview", bake/preview.hpp).
std::vector<EncodedFile> encode_outputs(const BakeOutput& baked, const BakeSpec& spec);

// manifest.json: normalised spec, version, device, stages run with their times, input facts,
// and per file its size and SHA-256.
nlohmann::json make_manifest(const BakeSpec& spec, const BakeOutput& baked,
                             const std::vector<EncodedFile>& files, const nlohmann::json& input);

// Temp file in the same folder + fsync + rename: a reader never sees a partial file.
void write_file_atomically(const std::string& path, const std::vector<std::byte>& bytes);

struct OneShotRequest {
  std::string height_path;
  std::string out_dir;
  BakeSpec spec;
};

// Returns the manifest it wrote. Errors as io::read_height_file and Engine::bake.
nlohmann::json run_oneshot(Engine& engine, const OneShotRequest& request,
                           const ProgressCallback& progress = {});

}  // namespace hbake
