#include "cl/program_cache.hpp"

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <system_error>
#include <vector>

#include "cl/cl_error.hpp"
#include "common/durable_file.hpp"
#include "common/error.hpp"
#include "common/sha256.hpp"

namespace hbake::cl {
namespace {

std::vector<unsigned char> read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return {};
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The cache is an optimisation: a binary that cannot be stored (read-only or full disk) is
// rebuilt next time, never an error of the build that made it.
void store_binary(const std::filesystem::path& path, const std::vector<unsigned char>& binary) {
  try {
    std::error_code ec;
    std::filesystem::create_directories(path.parent_path(), ec);
    const auto* first = reinterpret_cast<const std::byte*>(binary.data());
    write_file_atomically(path.string(), std::vector<std::byte>(first, first + binary.size()));
  } catch (const Error&) {
  }
}

std::string build_log(const ::cl::Program& program, const ::cl::Device& device) {
  try {
    return program.getBuildInfo<CL_PROGRAM_BUILD_LOG>(device);
  } catch (const ::cl::Error&) {
    return "(no build log)";
  }
}

void build_or_throw(::cl::Program& program, const ::cl::Device& device, const DeviceInfo& info,
                    const std::string& options) {
  try {
    program.build(std::vector<::cl::Device>{device}, options.c_str());
  } catch (const ::cl::Error& e) {
    if (e.err() == CL_BUILD_PROGRAM_FAILURE || e.err() == CL_INVALID_BUILD_OPTIONS) {
      throw Error(ErrorCode::device, std::string("clBuildProgram: ") + status_name(e.err()) +
                                         " on " + info.id + " with options '" + options + "'\n" +
                                         build_log(program, device));
    }
    throw_device_error(e, "building a program on " + info.id);
  }
}

}  // namespace

std::filesystem::path kernel_cache_dir() {
  if (const char* dir = std::getenv("HBAKE_CACHE_DIR"); dir && *dir) return dir;
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg)
    return std::filesystem::path(xdg) / "hbake" / "kernels";
  if (const char* home = std::getenv("HOME"); home && *home)
    return std::filesystem::path(home) / ".cache" / "hbake" / "kernels";
  return std::filesystem::temp_directory_path() / "hbake-kernels";
}

::cl::Program build_program(const ::cl::Context& context, const ::cl::Device& device,
                            const DeviceInfo& info, const std::string& source,
                            const std::string& options) {
  const std::string full_options = "-cl-std=CL1.2 " + options;
  const std::string key =
      sha256_hex(source + '\0' + full_options + '\0' + info.name + '\0' + info.version + '\0' +
                 info.driver_version + '\0' + info.platform);
  const auto path = kernel_cache_dir() / (key + ".bin");

  if (auto binary = read_file(path); !binary.empty()) {
    try {
      ::cl::Program program(context, std::vector<::cl::Device>{device},
                            ::cl::Program::Binaries{binary});
      program.build(std::vector<::cl::Device>{device}, full_options.c_str());
      return program;
    } catch (const ::cl::Error&) {
      // A stale or foreign binary: rebuild from source below and overwrite it.
    }
  }

  try {
    ::cl::Program program(context, source);
    build_or_throw(program, device, info, full_options);
    auto binaries = program.getInfo<CL_PROGRAM_BINARIES>();
    if (binaries.size() == 1 && !binaries.front().empty()) store_binary(path, binaries.front());
    return program;
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "creating a program on " + info.id);
  }
}

}  // namespace hbake::cl
