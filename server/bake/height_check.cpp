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

void check_albedo(const HeightField& heights, const HeightField* albedo, const BakeSpec& spec) {
  const bool wanted =
      spec.scene && spec.scene->interreflection && spec.scene->interreflection->albedo_map;
  if (wanted && !albedo)
    throw Error(ErrorCode::invalid_spec,
                "scene.interreflection.albedo is \"map\": send the albedo image with the job "
                "(multipart part 'albedo', --albedo FILE)",
                "scene.interreflection.albedo");
  if (!albedo) return;
  if (!wanted)
    throw Error(ErrorCode::invalid_spec,
                "an albedo image was sent but scene.interreflection.albedo is not \"map\"",
                "scene.interreflection.albedo");
  if (albedo->width != heights.width || albedo->height != heights.height ||
      albedo->values.size() != static_cast<std::size_t>(albedo->width) * albedo->height)
    throw Error(ErrorCode::invalid_image,
                "albedo image is " + std::to_string(albedo->width) + "x" +
                    std::to_string(albedo->height) + "; the height map is " +
                    std::to_string(heights.width) + "x" + std::to_string(heights.height),
                "albedo");
  for (std::size_t i = 0; i < albedo->values.size(); ++i) {
    const float v = albedo->values[i];
    if (!(v >= 0.0f && v <= 1.0f))
      throw Error(ErrorCode::invalid_image,
                  "albedo " + std::to_string(v) + " at texel (" +
                      std::to_string(i % static_cast<std::size_t>(albedo->width)) + ", " +
                      std::to_string(i / static_cast<std::size_t>(albedo->width)) +
                      ") is not in [0, 1]",
                  "albedo");
  }
}

}  // namespace hbake
