#include "bake/pipeline.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <optional>
#include <span>
#include <thread>

#include "bake/preview.hpp"
#include "common/durable_file.hpp"
#include "common/error.hpp"
#include "common/sha256.hpp"
#include "io/height_reader.hpp"

namespace hbake {

std::vector<EncodedFile> encode_outputs(const BakeOutput& baked, const BakeSpec& spec,
                                        const Provenance& provenance) {
  const std::string device = baked.device_id + " (" + baked.device_name + ")";
  // Maps are encoded (compressed and hashed) concurrently, at most one per hardware thread; the
  // bytes of each do not depend on the others, and the files keep the spec's order.
  std::vector<EncodedFile> files(baked.maps.size());
  std::vector<std::exception_ptr> errors(baked.maps.size());
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t i; (i = next.fetch_add(1)) < baked.maps.size();) {
      try {
        files[i] = encode_map_file(baked.maps[i], spec, device, provenance);
      } catch (...) {
        errors[i] = std::current_exception();
      }
    }
  };
  {
    const std::size_t n =
        std::min<std::size_t>(baked.maps.size(), std::max(1u, std::thread::hardware_concurrency()));
    std::vector<std::jthread> pool;
    for (std::size_t t = 1; t < n; ++t) pool.emplace_back(worker);
    worker();
  }
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  if (spec.preview) {
    MapImage p = make_preview(baked.maps, spec);
    add_provenance(p, spec, provenance);
    io::WriteOptions png;
    png.format = io::FileFormat::png16;
    EncodedFile f;
    f.map = "preview";
    f.file = "preview.png";
    f.bytes = io::encode_map(p, png);
    f.sha256 = sha256_hex(f.bytes);
    files.push_back(std::move(f));
  }
  return files;
}

nlohmann::json make_manifest(const BakeSpec& spec, const BakeOutput& baked,
                             const std::vector<EncodedFile>& files, const nlohmann::json& input,
                             const std::vector<std::string>& warnings, const std::string& job_id) {
  nlohmann::json stages = nlohmann::json::array();
  double total = 0.0;
  for (const auto& s : baked.stages) {
    stages.push_back({{"name", s.stage}, {"seconds", s.seconds}});
    total += s.seconds;
  }
  nlohmann::json outputs = nlohmann::json::array();
  for (const auto& f : files)
    outputs.push_back(
        {{"map", f.map}, {"file", f.file}, {"bytes", f.bytes.size()}, {"sha256", f.sha256}});
  nlohmann::json device = {
      {"id", baked.device_id}, {"name", baked.device_name}, {"lanes", baked.lanes}};
  // The OpenCL implementation and its version (absent for the exact path, which runs none).
  if (!baked.device_platform.empty()) {
    device["platform"] = baked.device_platform;
    device["version"] = baked.device_version;
    device["driver_version"] = baked.driver_version;
  }
  nlohmann::json manifest = {{"hbake_version", HBAKE_VERSION},
                             {"spec", spec.to_json()},
                             {"device", device},
                             {"input", input},
                             {"stages", stages},
                             {"chunks", baked.chunks},
                             {"plan", baked.plan},
                             {"seconds", total},
                             {"warnings", warnings},
                             {"outputs", outputs}};
  if (!job_id.empty()) manifest["job"] = job_id;
  return manifest;
}

namespace {

// A single-channel image: the height map (its spec channel) or the albedo ("luminance": RGB ->
// Rec. 709 luminance), from a file or from stored upload bytes named `name`.
HeightField read_image(const std::filesystem::path& path, const std::string& name,
                       const std::string& channel, std::int64_t max_pixels, const char* what,
                       std::function<void(int, int)> check_size = {},
                       io::HeightInfo* info = nullptr) {
  io::ReadOptions read;
  read.channel = channel;
  read.max_pixels = max_pixels;
  read.check_size = std::move(check_size);
  if (name.empty()) return io::read_height_file(path.string(), read, info);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw_file_error(std::string("cannot open ") + what, path.string());
  const std::string chars{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  return io::read_height_memory(std::as_bytes(std::span(chars.data(), chars.size())), name, read,
                                info);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

HeightField read_request_height(const PipelineRequest& request) {
  return read_image(request.height_path, request.height_name, request.spec.channel,
                    request.max_pixels, "height map");
}

PipelineResult run_pipeline(Engine& engine, const PipelineRequest& request,
                            const ProgressCallback& progress, const CancelToken* cancel) {
  using Clock = std::chrono::steady_clock;
  auto t0 = Clock::now();
  // A map too large for the device is refused from its header, before its pixels are decoded.
  io::HeightInfo info;
  const HeightField field = read_image(
      request.height_path, request.height_name, request.spec.channel, request.max_pixels,
      "height map",
      [&](int width, int height) { engine.check_fits(request.spec, request.plan, width, height); },
      &info);
  std::optional<HeightField> albedo;
  if (!request.albedo_path.empty())
    albedo = read_image(request.albedo_path, request.albedo_name, "luminance", request.max_pixels,
                        "albedo image");
  // What each file says it was baked from (a service job's input record has it already).
  nlohmann::json input = request.input.is_object() ? request.input : nlohmann::json::object();
  if (!input.contains("filename"))
    input["filename"] =
        request.height_name.empty() ? request.height_path.filename().string() : request.height_name;
  if (!input.contains("sha256")) input["sha256"] = sha256_file_hex(request.height_path.string());
  input["width"] = field.width;
  input["height"] = field.height;
  input["channel"] = info.channel;
  const double read_seconds = seconds_since(t0);

  BakeOutput baked =
      engine.bake(field, request.spec, request.plan, progress, cancel, albedo ? &*albedo : nullptr);
  baked.stages.insert(baked.stages.begin(), {"decode", read_seconds});

  t0 = Clock::now();
  Provenance provenance;
  provenance.job_id = request.job_id;
  provenance.input_filename = input.value("filename", std::string());
  provenance.input_sha256 = input.value("sha256", std::string());
  provenance.input_channel = info.channel;
  const auto files = encode_outputs(baked, request.spec, provenance);
  baked.stages.push_back({"encode", seconds_since(t0)});

  create_directories_durably(request.out_dir);
  t0 = Clock::now();
  for (const auto& f : files) write_file_atomically((request.out_dir / f.file).string(), f.bytes);
  baked.stages.push_back({"write", seconds_since(t0)});

  PipelineResult result;
  result.manifest = make_manifest(request.spec, baked, files, input, info.warnings, request.job_id);
  const std::string text = result.manifest.dump(2) + "\n";
  write_file_atomically(
      (request.out_dir / "manifest.json").string(),
      std::vector<std::byte>(reinterpret_cast<const std::byte*>(text.data()),
                             reinterpret_cast<const std::byte*>(text.data()) + text.size()));
  result.stages = std::move(baked.stages);
  result.warnings = std::move(info.warnings);
  return result;
}

}  // namespace hbake
