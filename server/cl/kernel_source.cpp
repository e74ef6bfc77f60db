#include "cl/kernel_source.hpp"

#include "cl/embedded_kernels.hpp"
#include "common/error.hpp"

namespace hbake::cl {

std::string compose_source(std::initializer_list<std::string_view> files) {
  return compose_source(std::vector<std::string_view>(files));
}

std::string compose_source(const std::vector<std::string_view>& files) {
  std::string source;
  for (std::string_view file : files) {
    bool found = false;
    for (const EmbeddedKernel& k : embedded_kernels()) {
      if (file == k.name) {
        source += "// ---- ";
        source += k.name;
        source += "\n";
        source += k.text;
        source += "\n";
        found = true;
        break;
      }
    }
    if (!found)
      throw Error(ErrorCode::internal, "kernel file '" + std::string(file) + "' is not embedded");
  }
  return source;
}

}  // namespace hbake::cl
