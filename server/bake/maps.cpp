#include "bake/maps.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "bake/spec_data.hpp"
#include "common/error.hpp"

namespace hbake {
namespace {

std::vector<std::string> rgb(const SpecData&) {
  return {"R", "G", "B"};
}
std::vector<std::string> grey(const SpecData&) {
  return {"Y"};
}
std::vector<std::string> horizon_channels(const SpecData& s) {
  return horizon_channel_names(s.horizon.map_azimuths);
}

std::vector<std::string> shadow_channels(const SpecData& s) {
  return shadow_channel_names(s.scene ? static_cast<int>(s.scene->fixed_lights().size()) : 0);
}

std::vector<Accumulator> none(const SpecData&) {
  return {};
}
// shadowed_normal: the seed's c, and with a scene its fit over the light domain (METHOD 9).
std::vector<Accumulator> needs_c(const SpecData& spec) {
  if (spec.uses_scene_projection()) return {Accumulator::c, Accumulator::scene_c};
  return {Accumulator::c};
}
std::vector<Accumulator> needs_ao(const SpecData&) {
  return {Accumulator::ao};
}
// bent normals: cosine weighting is normalize(c); uniform has its own integral.
std::vector<Accumulator> needs_bent(const SpecData& s) {
  return {s.bent_weighting == BentWeighting::cosine ? Accumulator::c : Accumulator::bent_uniform};
}
// The classic rnm needs only the normals.
std::vector<Accumulator> needs_rnm(const SpecData& s) {
  if (s.rnm_shadowed) return {Accumulator::rnm};
  return {};
}

int no_finalize_bit(const SpecData&) {
  return 0;
}

// ---- curvature: the signed mean curvature of z = H(x, y), H in texel units (METHOD 2) ----
//
// A quadratic z = a + b x + c y + d x^2 + e x y + f y^2 is fitted by least squares to the heights
// in a (2 rx + 1) x (2 ry + 1) window (rx = ry = curvature.radius, less where the map is smaller),
// and the curvature of the fitted surface is taken at the texel:
//   k = -((1 + Hx^2) Hyy - 2 Hx Hy Hxy + (1 + Hy^2) Hxx) / (2 (1 + Hx^2 + Hy^2)^(3/2)),
// convex positive (a sphere cap of radius R gives 1/R at its top). The window is symmetric
// about its centre, so b, c and e decouple and (a, d, f) solve a 3 x 3 system whose inverse
// depends only on rx, ry: the host computes it once (curvature_params) and the kernel only sums.
// wrap: the window is centred on the texel (wrapped reads); clamp: the window is moved inside
// the map and the fitted quadratic is evaluated at the texel (no edge texel is repeated). A fit
// reproduces every quadratic exactly, whatever the radius.

struct FitWindow {
  int rx, ry;
};

FitWindow fit_window(const SpecData& spec, int width, int height) {
  const int r = spec.params.integer("curvature.radius");
  return {std::min(r, (width - 1) / 2), std::min(r, (height - 1) / 2)};
}

HbSurfaceParams curvature_params(const SpecData& spec, int width, int height) {
  const FitWindow w = fit_window(spec, width, height);
  auto sum_pow = [](int r, int p) {
    double s = 0.0;
    for (int x = -r; x <= r; ++x) s += std::pow(x, p);
    return s;
  };
  const double nx = 2 * w.rx + 1, ny = 2 * w.ry + 1;
  const double sx2 = sum_pow(w.rx, 2), sx4 = sum_pow(w.rx, 4), sy2 = sum_pow(w.ry, 2),
               sy4 = sum_pow(w.ry, 4);
  const double s0 = nx * ny, s2x = sx2 * ny, s2y = sy2 * nx, s4x = sx4 * ny, s4y = sy4 * nx,
               s22 = sx2 * sy2;
  // Normal equations for (a, d, f), restricted to the coefficients the window can see.
  double m[3][3] = {{s0, s2x, s2y}, {s2x, s4x, s22}, {s2y, s22, s4y}};
  const bool active[3] = {true, w.rx > 0, w.ry > 0};
  for (int i = 0; i < 3; ++i)
    if (!active[i])
      for (int j = 0; j < 3; ++j) m[i][j] = m[j][i] = (i == j ? 1.0 : 0.0);
  // Inverse by cofactors (3 x 3, well conditioned for these windows).
  const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                     m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                     m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  double inv[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const int r0 = (j + 1) % 3, r1 = (j + 2) % 3, c0 = (i + 1) % 3, c1 = (i + 2) % 3;
      inv[i][j] = (m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]) / det;
    }
  HbSurfaceParams p{};
  p.p[0] = w.rx > 0 ? static_cast<float>(1.0 / s2x) : 0.0f;
  p.p[1] = w.ry > 0 ? static_cast<float>(1.0 / s2y) : 0.0f;
  p.p[2] = w.rx > 0 && w.ry > 0 ? static_cast<float>(1.0 / s22) : 0.0f;
  for (int j = 0; j < 3; ++j) {
    p.p[3 + j] = active[1] && active[j] ? static_cast<float>(inv[1][j]) : 0.0f;
    p.p[6 + j] = active[2] && active[j] ? static_cast<float>(inv[2][j]) : 0.0f;
  }
  p.i[0] = w.rx;
  p.i[1] = w.ry;
  return p;
}

void curvature_reference(const HeightField& field, const SpecData& spec, float* out) {
  const int w = field.width, h = field.height;
  const FitWindow win = fit_window(spec, w, h);
  const HbSurfaceParams p = curvature_params(spec, w, h);
  const bool wrap = spec.borders == Borders::wrap;
  const double scale = spec.depth * w;  // heights in texel units
  auto height_at = [&](int col, int row) {
    if (wrap) {
      col = ((col % w) + w) % w;
      row = ((row % h) + h) % h;
    }
    return static_cast<double>(field.at(col, row)) * scale;
  };
  for (int row = 0; row < h; ++row)
    for (int col = 0; col < w; ++col) {
      const int cx = wrap ? col : std::clamp(col, win.rx, w - 1 - win.rx);
      const int cy = wrap ? row : std::clamp(row, win.ry, h - 1 - win.ry);
      const double z0 = height_at(cx, cy);
      double sz = 0, sxz = 0, syz = 0, sxyz = 0, sxxz = 0, syyz = 0;
      for (int dr = -win.ry; dr <= win.ry; ++dr)
        for (int dc = -win.rx; dc <= win.rx; ++dc) {
          const double x = dc, y = -dr;  // +y is up the image
          const double z = height_at(cx + dc, cy + dr) - z0;
          sz += z;
          sxz += x * z;
          syz += y * z;
          sxyz += x * y * z;
          sxxz += x * x * z;
          syyz += y * y * z;
        }
      const double b = sxz * p.p[0], c = syz * p.p[1], e = sxyz * p.p[2];
      const double d = p.p[3] * sz + p.p[4] * sxxz + p.p[5] * syyz;
      const double f = p.p[6] * sz + p.p[7] * sxxz + p.p[8] * syyz;
      const double ox = col - cx, oy = -(row - cy);
      const double hx = b + 2 * d * ox + e * oy, hy = c + e * ox + 2 * f * oy;
      // The kernel's scaled form (curvature.cl), finite up to the engine's height limit.
      const double s = std::max({1.0, std::abs(hx), std::abs(hy)});
      const double a = hx / s, bb = hy / s, u = 1.0 / s;
      const double g = u * u + a * a + bb * bb;
      const double n = 2 * f * (u * u + a * a) - 2 * a * bb * e + 2 * d * (u * u + bb * bb);
      out[static_cast<std::size_t>(row) * w + col] =
          static_cast<float>(-n / (2 * s * g * std::sqrt(g)));
    }
}

int curvature_samples(const SpecData& s) {
  const int side = 2 * s.params.integer("curvature.radius") + 1;
  return side * side;
}

const SurfaceKernel kCurvature{"curvature.cl",   "curvature_map",
                               curvature_params, curvature_reference,
                               2.0e-9,  // per texel x window sample (PoCL, 2 cores)
                               curvature_samples};

// The cavity map (kernels/cavity.cl, docs/method.md "Cavity"): max(0, mean_window(H) - H) / r
// over the (2r + 1)^2 window, r = cavity.radius, reads by the border rule.
HbSurfaceParams cavity_params(const SpecData& spec, int, int) {
  const int r = spec.params.integer("cavity.radius");
  HbSurfaceParams p{};
  p.i[0] = r;
  p.p[0] = static_cast<float>(1.0 / ((2.0 * r + 1) * (2.0 * r + 1) * r));
  return p;
}

void cavity_reference(const HeightField& field, const SpecData& spec, float* out) {
  const int w = field.width, h = field.height, r = spec.params.integer("cavity.radius");
  const bool wrap = spec.borders == Borders::wrap;
  const double scale = spec.depth * w;  // heights in texel units
  auto height_at = [&](int col, int row) {
    col = wrap ? ((col % w) + w) % w : std::clamp(col, 0, w - 1);
    row = wrap ? ((row % h) + h) % h : std::clamp(row, 0, h - 1);
    return static_cast<double>(field.at(col, row)) * scale;
  };
  const double n = (2.0 * r + 1) * (2.0 * r + 1);
  for (int row = 0; row < h; ++row)
    for (int col = 0; col < w; ++col) {
      const double h0 = height_at(col, row);
      double sum = 0.0;
      for (int dr = -r; dr <= r; ++dr)
        for (int dc = -r; dc <= r; ++dc) sum += height_at(col + dc, row + dr) - h0;
      out[static_cast<std::size_t>(row) * w + col] =
          static_cast<float>(std::max(0.0, sum / (n * r)));
    }
}

int cavity_samples(const SpecData& s) {
  const int side = 2 * s.params.integer("cavity.radius") + 1;
  return side * side;
}

const SurfaceKernel kCavity{"cavity.cl",   "cavity_map", cavity_params, cavity_reference,
                            2.0e-9,  // per texel x window sample, as curvature's (PoCL, 2 cores)
                            cavity_samples};

}  // namespace

const std::vector<AccumulatorInfo>& accumulator_table() {
  static const std::vector<AccumulatorInfo> table = {
      {Accumulator::c, "c", HB_ACC_C, HB_ACC_C_PLANES},
      {Accumulator::ao, "ao", HB_ACC_AO, HB_ACC_AO_PLANES},
      {Accumulator::bent_uniform, "bent_uniform", HB_ACC_BENT_UNIFORM, HB_ACC_BENT_PLANES},
      {Accumulator::rnm, "rnm", HB_ACC_RNM, HB_ACC_RNM_PLANES},
      {Accumulator::scene_c, "scene_c", HB_ACC_C_SCENE, HB_ACC_SCENE_PLANES},
  };
  return table;
}

const AccumulatorInfo& accumulator_info(Accumulator a) {
  for (const auto& info : accumulator_table())
    if (info.id == a) return info;
  throw std::logic_error("accumulator missing from the table");
}

const std::vector<MapDescriptor>& map_table() {
  static const std::vector<MapDescriptor> table = {
      {MapKind::normal, "normal", "the height gradient's normal (central differences)",
       MapSource::finalize, MapEncoding::signed_unit, rgb, none, true,
       [](const SpecData&) { return HB_OUT_NORMAL; }, true, nullptr, nullptr},
      {MapKind::shadowed_normal, "shadowed_normal",
       "c: decode with max(0, L.c); never renormalise it", MapSource::finalize,
       MapEncoding::signed_unit, rgb, needs_c, true,
       [](const SpecData&) { return HB_OUT_SHADOWED_NORMAL; }, true, nullptr, nullptr},
      {MapKind::ao, "ao", "cosine-weighted visibility", MapSource::finalize, MapEncoding::unit,
       grey, needs_ao, true, [](const SpecData&) { return HB_OUT_AO; }, false, nullptr, nullptr},
      {MapKind::bent_normal, "bent_normal",
       "mean visible direction, cosine (normalize(c)) or uniform weighting", MapSource::finalize,
       MapEncoding::signed_unit, rgb, needs_bent, true,
       [](const SpecData& s) {
         return s.bent_weighting == BentWeighting::cosine ? HB_OUT_BENT_COSINE
                                                          : HB_OUT_BENT_UNIFORM;
       },
       true, nullptr, nullptr},
      {MapKind::horizon, "horizon",
       "sin of the horizon elevation toward K azimuths (360 j / K degrees, CCW from +x)",
       MapSource::horizons, MapEncoding::signed_unit, horizon_channels, none, false,
       no_finalize_bit, false, nullptr, nullptr},
      {MapKind::rnm, "rnm",
       "radiosity normal map weights in Valve's basis, shade sum w_i max(0, L.b_i)",
       MapSource::finalize, MapEncoding::unit, rgb, needs_rnm, true,
       [](const SpecData&) { return HB_OUT_RNM; }, false, nullptr, nullptr},
      {MapKind::curvature, "curvature",
       "signed mean curvature of the surface (1/texels, convex positive), smoothed over "
       "curvature.radius",
       MapSource::surface, MapEncoding::signed_scaled, grey, none, false, no_finalize_bit, false,
       &kCurvature, "hbake:k_max"},
      {MapKind::shadow, "shadow",
       "visibility of each fixed light of the scene: the fraction of its disk above the horizon",
       MapSource::lights, MapEncoding::unit, shadow_channels, none, false, no_finalize_bit, false,
       nullptr, nullptr},
      {MapKind::cavity, "cavity",
       "how far each texel sits below the mean of its window (cavity.radius), per texel of "
       "radius: 0 on flat, sloped and convex ground",
       MapSource::surface, MapEncoding::signed_scaled, grey, none, false, no_finalize_bit, false,
       &kCavity, "hbake:cavity_max"},
  };
  return table;
}

const MapDescriptor& map_info(MapKind kind) {
  for (const auto& d : map_table())
    if (d.kind == kind) return d;
  throw std::logic_error("map missing from the table");
}

const MapDescriptor* find_map(std::string_view name) {
  for (const auto& d : map_table())
    if (name == d.name) return &d;
  return nullptr;
}

const char* map_name(MapKind kind) {
  return map_info(kind).name;
}

std::vector<std::string> map_names() {
  std::vector<std::string> out;
  for (const auto& d : map_table()) out.emplace_back(d.name);
  return out;
}

std::vector<MapImage> in_spec_order(const SpecData& spec, std::vector<MapImage> produced) {
  std::vector<MapImage> out;
  for (MapKind k : spec.outputs)
    for (auto& m : produced)
      if (m.name == map_name(k)) out.push_back(std::move(m));
  return out;
}

MapImage make_map(MapKind kind, const SpecData& spec, int width, int height) {
  const MapDescriptor& d = map_info(kind);
  MapImage m;
  m.name = d.name;
  m.width = width;
  m.height = height;
  m.channel_names = d.channels(spec);
  m.is_signed = d.encoding != MapEncoding::unit;
  m.pixels.assign(static_cast<std::size_t>(width) * height * m.channel_names.size(), 0.0f);
  return m;
}

std::vector<std::string> shadow_channel_names(int lights) {
  std::vector<std::string> names;
  for (int i = 0; i < lights; ++i) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "s%02d", i);
    names.emplace_back(buf);
  }
  return names;
}

std::vector<std::string> horizon_channel_names(int azimuths) {
  std::vector<std::string> names;
  const int digits = azimuths > 100 ? 3 : 2;
  for (int j = 0; j < azimuths; ++j) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "h%0*d", digits, j);
    names.emplace_back(buf);
  }
  return names;
}

double max_abs_value(const MapImage& m) {
  double v = 0.0;
  for (float x : m.pixels)
    if (std::isfinite(x)) v = std::max(v, static_cast<double>(std::abs(x)));
  return v > 0.0 ? v : 1.0;
}

MapImage to_file_values(const MapImage& baked, bool offset) {
  const MapDescriptor* d = find_map(baked.name);
  if (!d) throw Error(ErrorCode::internal, "no map '" + baked.name + "' in the map table");
  MapImage m = baked;
  m.is_signed = false;
  // Only a map with signed values says how they are stored: unit maps are stored as they are.
  if (d->encoding == MapEncoding::unit) return m;
  const bool transform = offset;
  m.attributes["hbake:encoding"] = transform ? "offset" : "signed";
  if (!transform) return m;
  double scale = 1.0;
  if (d->encoding == MapEncoding::signed_scaled) {
    scale = max_abs_value(baked);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", scale);
    m.attributes[d->scale_attribute] = buf;
  }
  const float k = static_cast<float>(0.5 / scale);
  for (float& v : m.pixels) v = k * v + 0.5f;
  return m;
}

MapImage from_file_values(const MapImage& decoded, MapKind kind) {
  const MapDescriptor& d = map_info(kind);
  MapImage m = decoded;
  m.name = d.name;
  m.is_signed = d.encoding != MapEncoding::unit;
  const auto enc = decoded.attributes.find("hbake:encoding");
  const bool offset = enc != decoded.attributes.end() && enc->second == "offset";
  m.attributes.erase("hbake:encoding");
  if (!offset || d.encoding == MapEncoding::unit) return m;
  double scale = 1.0;
  if (d.encoding == MapEncoding::signed_scaled) {
    const auto it = decoded.attributes.find(d.scale_attribute);
    if (it == decoded.attributes.end())
      throw Error(ErrorCode::invalid_image, std::string("stored map '") + d.name + "' has no " +
                                                d.scale_attribute + " in its header");
    scale = std::stod(it->second);
    m.attributes.erase(d.scale_attribute);
  }
  for (float& v : m.pixels) v = static_cast<float>((2.0 * v - 1.0) * scale);
  return m;
}

void preview_rgb(MapEncoding encoding, const float* texel, int channels, double scale,
                 float out[3]) {
  auto shown = [&](float v) {
    switch (encoding) {
      case MapEncoding::unit:
        return v;
      case MapEncoding::signed_unit:
        return 0.5f * v + 0.5f;
      case MapEncoding::signed_scaled:
        return static_cast<float>(0.5 + 0.5 * v / scale);
    }
    return v;
  };
  for (int a = 0; a < 3; ++a)
    out[a] = std::clamp(shown(channels == 3 ? texel[a] : texel[0]), 0.0f, 1.0f);
}

}  // namespace hbake
