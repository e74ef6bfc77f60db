#include "bake/oneshot.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>

#include "bake/preview.hpp"
#include "common/error.hpp"
#include "common/sha256.hpp"
#include "io/height_reader.hpp"

namespace hbake {
namespace {

[[noreturn]] void io_fail(const std::string& what, const std::string& path) {
  throw Error(ErrorCode::io, what + " '" + path + "': " + std::strerror(errno));
}

}  // namespace

std::vector<EncodedFile> encode_outputs(const BakeOutput& baked, const BakeSpec& spec) {
  std::vector<EncodedFile> files;
  const std::string device = baked.device_id + " (" + baked.device_name + ")";
  for (const MapImage& m : baked.maps) files.push_back(encode_map_file(m, spec, device));
  if (spec.preview) {
    MapImage p = make_preview(baked.maps, spec);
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
                             const std::vector<EncodedFile>& files, const nlohmann::json& input) {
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
  return {
      {"hbake_version", HBAKE_VERSION},
      {"spec", spec.to_json()},
      {"device", {{"id", baked.device_id}, {"name", baked.device_name}, {"lanes", baked.lanes}}},
      {"input", input},
      {"stages", stages},
      {"chunks", baked.chunks},
      {"seconds", total},
      {"outputs", outputs}};
}

void write_file_atomically(const std::string& path, const std::vector<std::byte>& bytes) {
  static std::atomic<unsigned> counter{0};
  const std::string temp =
      path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter.fetch_add(1));
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) io_fail("cannot create", temp);
  std::size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int saved = errno;
      ::close(fd);
      ::unlink(temp.c_str());
      errno = saved;
      io_fail("cannot write", temp);
    }
    written += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    ::unlink(temp.c_str());
    io_fail("cannot flush", temp);
  }
  if (::rename(temp.c_str(), path.c_str()) != 0) {
    ::unlink(temp.c_str());
    io_fail("cannot rename into", path);
  }
}

nlohmann::json run_oneshot(Engine& engine, const OneShotRequest& request,
                           const ProgressCallback& progress) {
  using Clock = std::chrono::steady_clock;
  auto t0 = Clock::now();
  io::ReadOptions read;
  read.channel = request.spec.channel;
  const HeightField field = io::read_height_file(request.height_path, read);
  const double read_seconds = std::chrono::duration<double>(Clock::now() - t0).count();

  BakeOutput baked = engine.bake(field, request.spec, progress);
  baked.stages.insert(baked.stages.begin(), {"decode", read_seconds});

  t0 = Clock::now();
  const auto files = encode_outputs(baked, request.spec);
  baked.stages.push_back({"encode", std::chrono::duration<double>(Clock::now() - t0).count()});

  std::error_code ec;
  std::filesystem::create_directories(request.out_dir, ec);
  if (ec) throw Error(ErrorCode::io, "cannot create '" + request.out_dir + "': " + ec.message());
  t0 = Clock::now();
  for (const auto& f : files)
    write_file_atomically((std::filesystem::path(request.out_dir) / f.file).string(), f.bytes);
  baked.stages.push_back({"write", std::chrono::duration<double>(Clock::now() - t0).count()});

  const nlohmann::json input = {
      {"file", request.height_path}, {"width", field.width}, {"height", field.height}};
  nlohmann::json manifest = make_manifest(request.spec, baked, files, input);
  const std::string text = manifest.dump(2) + "\n";
  write_file_atomically(
      (std::filesystem::path(request.out_dir) / "manifest.json").string(),
      std::vector<std::byte>(reinterpret_cast<const std::byte*>(text.data()),
                             reinterpret_cast<const std::byte*>(text.data()) + text.size()));
  return manifest;
}

}  // namespace hbake
