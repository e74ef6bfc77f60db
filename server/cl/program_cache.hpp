// Internal to server/cl: program builds through an on-disk binary cache.
// Key: SHA-256 of (source, options, device name, device version, driver version, platform).
// Directory: $HBAKE_CACHE_DIR, else $XDG_CACHE_HOME/hbake/kernels, else ~/.cache/hbake/kernels.
// A missing, unreadable or rejected binary falls back to a source build; a cache that cannot
// be written is not an error (the build result is still used).
#pragma once

#include <CL/opencl.hpp>

#include <filesystem>
#include <string>

#include "cl/device_info.hpp"

namespace hbake::cl {

std::filesystem::path kernel_cache_dir();

::cl::Program build_program(const ::cl::Context& context, const ::cl::Device& device,
                            const DeviceInfo& info, const std::string& source,
                            const std::string& options);

}  // namespace hbake::cl
