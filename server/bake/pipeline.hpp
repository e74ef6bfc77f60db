// The bake pipeline, one home for `hbaked bake` and the service's workers: read the height file,
// bake, encode every map, write DIR/<map>.<ext> and DIR/manifest.json atomically. Both run
// run_pipeline, so a one-shot bake and a service bake produce the same bytes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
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

struct PipelineRequest {
  std::filesystem::path height_path;
  // The upload's file name when height_path has none (the service stores "input"): it picks the
  // decoder and names the image in errors. Empty: height_path itself.
  std::string height_name;
  std::int64_t max_pixels = std::int64_t{1} << 28;  // io::ReadOptions::max_pixels
  // The albedo image (scene.interreflection.albedo "map"), empty: none; albedo_name as
  // height_name.
  std::filesystem::path albedo_path;
  std::string albedo_name;
  std::filesystem::path out_dir;  // created if missing
  BakeSpec spec;
  // The plan the spec was given (planner.hpp): a job's, made at submission; plan_bake(spec) where
  // nothing was planned before the heights are read (Engine::bake refines it by them).
  Plan plan;
  // The manifest's "input" (file name, size, hash: what the caller knows); the decoded width and
  // height are set in it.
  nlohmann::json input = nlohmann::json::object();
};

struct PipelineResult {
  nlohmann::json manifest;        // as written to out_dir/manifest.json
  std::vector<StageTime> stages;  // decode, the engine's stages, encode, write
};

// The height field a request bakes (its spec's channel, its size limit), as run_pipeline reads it.
HeightField read_request_height(const PipelineRequest& request);

// Errors as io::read_height_file / io::read_height_memory, Engine::bake (Error(canceled) once
// `cancel` is set) and write_file_atomically.
PipelineResult run_pipeline(Engine& engine, const PipelineRequest& request,
                            const ProgressCallback& progress = {},
                            const CancelToken* cancel = nullptr);

}  // namespace hbake
