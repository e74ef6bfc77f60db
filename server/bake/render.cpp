#include "bake/render.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "common/error.hpp"

namespace hbake::render {

namespace {

const MapImage& need(const MapImage* m, int channels, const char* what) {
  if (!m || m->channels() != channels ||
      m->pixels.size() != static_cast<std::size_t>(m->width) * m->height * channels)
    throw Error(ErrorCode::internal, std::string("render: missing or malformed map ") + what);
  return *m;
}

Vec3 at3(const MapImage& m, std::size_t i) {
  return {m.pixels[3 * i], m.pixels[3 * i + 1], m.pixels[3 * i + 2]};
}

double dot(const Vec3& a, const Vec3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

// V(L) for a texel: L's elevation above the exact horizon at L's azimuth.
bool visible(const reference::PreparedMap& map, int col, int row, const Vec3& light) {
  const double horizontal = std::hypot(light[0], light[1]);
  if (horizontal == 0.0) return light[2] > 0.0;  // the zenith: above any finite horizon
  const double slope = reference::horizon_slope(map, col, row, std::atan2(light[1], light[0]));
  // elevation > atan(slope)  <=>  L_z > slope |L_xy| (no angle; slope -inf: always visible).
  return light[2] > slope * horizontal;
}

}  // namespace

const char* method_name(Method m) {
  switch (m) {
    case Method::ground_truth:
      return "ground_truth";
    case Method::classic_normal:
      return "normal";
    case Method::bent_normal:
      return "bent_normal";
    case Method::rnm:
      return "rnm";
    case Method::shadowed_normal:
      return "shadowed_normal";
  }
  return "?";
}

std::optional<Method> method_from_name(std::string_view name) {
  for (Method m : {Method::ground_truth, Method::classic_normal, Method::bent_normal, Method::rnm,
                   Method::shadowed_normal})
    if (name == method_name(m)) return m;
  return std::nullopt;
}

Vec3 light_direction(double elevation, double azimuth) {
  return {std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth),
          std::sin(elevation)};
}

std::vector<float> shade(Method m, const MethodMaps& maps, const Vec3& light) {
  auto each = [](const MapImage& img, auto f) {
    const std::size_t n = static_cast<std::size_t>(img.width) * img.height;
    std::vector<float> out(n);
    for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<float>(f(i));
    return out;
  };
  switch (m) {
    case Method::classic_normal: {
      const MapImage& n = need(maps.normal, 3, "normal");
      return each(n, [&](std::size_t i) { return std::max(0.0, dot(light, at3(n, i))); });
    }
    case Method::shadowed_normal: {
      const MapImage& c = need(maps.shadowed_normal, 3, "shadowed_normal");
      return each(c, [&](std::size_t i) { return std::max(0.0, dot(light, at3(c, i))); });
    }
    case Method::bent_normal: {
      const MapImage& b = need(maps.bent_normal, 3, "bent_normal");
      const MapImage& ao = need(maps.ao, 1, "ao");
      return each(
          b, [&](std::size_t i) { return ao.pixels[i] * std::max(0.0, dot(light, at3(b, i))); });
    }
    case Method::rnm: {
      const MapImage& w = need(maps.rnm, 3, "rnm");
      double lobe[3];
      for (std::size_t k = 0; k < 3; ++k)
        lobe[k] = std::max(0.0, dot(light, reference::rnm_basis()[k]));
      return each(w, [&](std::size_t i) {
        return w.pixels[3 * i] * lobe[0] + w.pixels[3 * i + 1] * lobe[1] +
               w.pixels[3 * i + 2] * lobe[2];
      });
    }
    case Method::ground_truth:
      break;
  }
  throw Error(ErrorCode::internal, "render: the ground truth needs the height field");
}

double ground_truth_texel(const reference::PreparedMap& map, int col, int row, const Vec3& light) {
  const double lambert = std::max(0.0, dot(light, reference::normal_at(map, col, row)));
  return lambert > 0.0 && visible(map, col, row, light) ? lambert : 0.0;
}

std::vector<float> ground_truth(const reference::PreparedMap& map, const Vec3& light) {
  std::vector<float> out(static_cast<std::size_t>(map.width()) * map.height());
  for (int row = 0; row < map.height(); ++row)
    for (int col = 0; col < map.width(); ++col)
      out[static_cast<std::size_t>(row) * map.width() + col] =
          static_cast<float>(ground_truth_texel(map, col, row, light));
  return out;
}

std::vector<float> uniform_sky(Method m, const MethodMaps& maps) {
  auto each = [](const MapImage& img, auto f) {
    const std::size_t n = static_cast<std::size_t>(img.width) * img.height;
    std::vector<float> out(n);
    for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<float>(f(i));
    return out;
  };
  // (1/pi) int_{z>0} max(0, L.v) dL = (|v| + v_z) / 2 (the sky-view factor of a plane tilted
  // to v, times |v|).
  auto sky = [](const Vec3& v) { return (std::sqrt(dot(v, v)) + v[2]) / 2.0; };
  switch (m) {
    case Method::classic_normal: {
      const MapImage& n = need(maps.normal, 3, "normal");
      return each(n, [&](std::size_t i) { return sky(at3(n, i)); });
    }
    case Method::shadowed_normal: {
      const MapImage& c = need(maps.shadowed_normal, 3, "shadowed_normal");
      return each(c, [&](std::size_t i) { return sky(at3(c, i)); });
    }
    case Method::bent_normal: {
      const MapImage& b = need(maps.bent_normal, 3, "bent_normal");
      const MapImage& ao = need(maps.ao, 1, "ao");
      return each(b, [&](std::size_t i) { return ao.pixels[i] * sky(at3(b, i)); });
    }
    case Method::rnm: {
      const MapImage& w = need(maps.rnm, 3, "rnm");
      const double k = (1.0 + 1.0 / std::sqrt(3.0)) / 2.0;
      return each(w, [&](std::size_t i) {
        return k * (w.pixels[3 * i] + w.pixels[3 * i + 1] + w.pixels[3 * i + 2]);
      });
    }
    case Method::ground_truth: {
      const MapImage& ao = need(maps.ao, 1, "ao");
      return each(ao, [&](std::size_t i) { return ao.pixels[i]; });
    }
  }
  return {};
}

}  // namespace hbake::render
