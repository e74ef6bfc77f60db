// Kernel sources embedded at build time (kernels/embed.cmake): one entry per file under kernels/.
#pragma once

#include <span>

namespace hbake::cl {

struct EmbeddedKernel {
  const char* name;  // path relative to kernels/, e.g. "horizon_march.cl"
  const char* text;
};

std::span<const EmbeddedKernel> embedded_kernels();

}  // namespace hbake::cl
