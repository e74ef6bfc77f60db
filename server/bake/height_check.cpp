#include "bake/height_check.hpp"

#include <cmath>
#include <cstddef>
#include <sstream>
#include <string>

#include "common/error.hpp"

namespace hbake {

void check_heights(const HeightField& field, double depth) {
  if (field.width <= 0 || field.height <= 0 ||
      field.values.size() != static_cast<std::size_t>(field.width) * field.height)
    throw Error(ErrorCode::invalid_image, "height field is empty or inconsistent");
  const double scale = depth * field.width;
  auto texel = [&](std::size_t i) {
    return "texel (" + std::to_string(i % static_cast<std::size_t>(field.width)) + ", " +
           std::to_string(i / static_cast<std::size_t>(field.width)) + ")";
  };
  for (std::size_t i = 0; i < field.values.size(); ++i) {
    const float v = field.values[i];
    if (!std::isfinite(v))
      throw Error(ErrorCode::non_finite,
                  std::string(std::isnan(v) ? "NaN" : "Inf") + " height at " + texel(i));
    if (std::abs(static_cast<double>(v) * scale) > kMaxTexelHeight) {
      std::ostringstream m;
      m << "height " << v << " at " << texel(i) << " is " << std::abs(v * scale)
        << " texels at depth " << depth << " and width " << field.width << ", over the limit of "
        << kMaxTexelHeight << " texels: lower the depth or rescale the heights";
      throw Error(ErrorCode::invalid_image, m.str());
    }
  }
}

}  // namespace hbake
