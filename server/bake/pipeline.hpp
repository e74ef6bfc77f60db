// The bake pipeline, one home for `hbaked bake` and the service's workers: read the height file,
// bake, encode every map, write DIR/<map>.<ext> and DIR/manifest.json atomically. Both run
// run_pipeline, so a one-shot bake and a service bake produce the same maps: the same bytes but for
// the header attribute hbake:job, which only a service job has (bake/map_file.hpp Provenance).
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
// header metadata (encode_map_file: normalised spec, version, device, the provenance, and
// normal_y and encoding where they mean something) to every map. With spec.preview, a last
// file preview.png (map "preview", bake/preview.hpp) with the same provenance.
std::vector<EncodedFile> encode_outputs(const BakeOutput& baked, const BakeSpec& spec,
                                        const Provenance& provenance = {});

// manifest.json: normalised spec, version, device, stages run with their times, input facts
// (with the channel used), the input's warnings (io::HeightInfo), the job id when there is one,
// and per file its size and SHA-256.
nlohmann::json make_manifest(const BakeSpec& spec, const BakeOutput& baked,
                             const std::vector<EncodedFile>& files, const nlohmann::json& input,
                             const std::vector<std::string>& warnings = {},
                             const std::string& job_id = "");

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
  // The service's job id, written into every file (hbake:job) and the manifest; empty for a
  // one-shot bake.
  std::string job_id;
  BakeSpec spec;
  // The plan the spec was given (planner.hpp): a job's, made at submission; plan_bake(spec) where
  // nothing was planned before the heights are read (Engine::bake refines it by them).
  Plan plan;
  // The manifest's "input" (file name, size, hash: what the caller knows); the decoded width,
  // height and channel used are set in it, and the file name and SHA-256 when it lacks them.
  nlohmann::json input = nlohmann::json::object();
};

struct PipelineResult {
  nlohmann::json manifest;            // as written to out_dir/manifest.json
  std::vector<StageTime> stages;      // decode, the engine's stages, encode, write
  std::vector<std::string> warnings;  // the input's (io::HeightInfo), as in the manifest
};

// The height field a request bakes (its spec's channel, its size limit), as run_pipeline reads it.
HeightField read_request_height(const PipelineRequest& request);

// Errors as io::read_height_file / io::read_height_memory, Engine::bake (Error(canceled) once
// `cancel` is set) and write_file_atomically.
PipelineResult run_pipeline(Engine& engine, const PipelineRequest& request,
                            const ProgressCallback& progress = {},
                            const CancelToken* cancel = nullptr);

}  // namespace hbake
