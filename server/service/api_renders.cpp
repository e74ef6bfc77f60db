// Images made on request, on the CPU: render.png (a lit render of the job's maps, or the ground
// truth from its height field) and height.png, at most kMaxRenders at once.
#include <httplib.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <system_error>

#include "bake/map_file.hpp"
#include "bake/maps.hpp"
#include "bake/pipeline.hpp"
#include "bake/preview.hpp"
#include "bake/render.hpp"
#include "common/height_field.hpp"
#include "io/map_writer.hpp"
#include "service/api_errors.hpp"
#include "service/api_files.hpp"
#include "service/api_handlers.hpp"
#include "service/api_identity.hpp"
#include "service/data_dir.hpp"

namespace hbake::service {
namespace {

// The texels a ground-truth render may cost: each is a reference horizon walk on the CPU, in the
// request's thread, searched at most kGroundTruthReachWidths map widths far (a flat row under
// a grazing light walks that far): a few seconds at worst.
constexpr std::int64_t kGroundTruthMaxTexels = std::int64_t{512} * 512;
constexpr double kGroundTruthReachWidths = 2.0;
// render.png and height.png decode images and shade on the CPU in the handler's thread: at most
// this many at once, the rest 503 with Retry-After (the handler threads stay free for the API).
constexpr int kMaxRenders = 2;

// A slot for a render, released when it goes out of scope; 503 busy when none is free.
class RenderSlot {
 public:
  explicit RenderSlot(ApiContext& ctx) : ctx_(ctx) {
    if (ctx_.renders.fetch_add(1) >= kMaxRenders) {
      ctx_.renders.fetch_sub(1);
      throw ApiError{503, "busy",
                     std::to_string(kMaxRenders) + " renders are being made; retry shortly", "", 1};
    }
  }
  ~RenderSlot() { ctx_.renders.fetch_sub(1); }
  RenderSlot(const RenderSlot&) = delete;
  RenderSlot& operator=(const RenderSlot&) = delete;

 private:
  ApiContext& ctx_;
};

double query_number(const httplib::Request& req, const char* key, double fallback) {
  if (!req.has_param(key)) return fallback;
  const std::string v = req.get_param_value(key);
  double x = 0;
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
  if (ec != std::errc() || end != v.data() + v.size() || !std::isfinite(x))
    throw ApiError{422, "invalid_argument",
                   std::string(key) + " must be a number of degrees, got '" + v + "'", key};
  return x;
}

void send_png(httplib::Response& res, const MapImage& image) {
  const auto bytes = io::encode_map(image, {io::FileFormat::png16, io::PixelType::half, "zip"});
  res.set_header("Cache-Control", "no-cache");
  res.set_content(std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                  "image/png");
}

}  // namespace

// GET /v1/jobs/{id}/height.png: the job's height field as its bake read it (the spec's channel),
// 16-bit gray over [lo, hi] = [0, 1], widened to the field's range when it leaves it (float
// images); X-Hbake-Height-Range: "lo hi". Height h = lo + v (hi - lo), in units of depth.
void get_height(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1];
  const JobRecord job = must_get(ctx, id, caller(ctx, req));
  const RenderSlot slot(ctx);
  const HeightField field = read_request_height(
      job_pipeline_request(ctx.options.data_dir, job, ctx.options.max_pixels, job.attempts));
  float lo = 0.0f, hi = 1.0f;
  for (float h : field.values) {
    lo = std::min(lo, h);
    hi = std::max(hi, h);
  }
  MapImage out;
  out.name = "height";
  out.width = field.width;
  out.height = field.height;
  out.channel_names = {"Y"};
  out.pixels.resize(field.values.size());
  for (std::size_t i = 0; i < out.pixels.size(); ++i)
    out.pixels[i] = (field.values[i] - lo) / (hi - lo);
  char range[64];
  std::snprintf(range, sizeof range, "%.9g %.9g", lo, hi);
  out.attributes["hbake:height_range"] = range;
  res.set_header("X-Hbake-Height-Range", range);
  send_png(res, out);
}

// GET /v1/jobs/{id}/render.png?method=M&elevation=E&azimuth=A: the lit render of METHOD 5 under
// a distant light (degrees, tangent frame), as server/bake/render computes it, 16-bit gray
// clamped to [0, 1]: `normal`, `bent_normal` (with ao), `rnm`, `shadowed_normal` from the job's
// maps (a succeeded job that baked them), `ground_truth` from its height field (exact reference
// horizons within kGroundTruthReachWidths widths; maps of at most kGroundTruthMaxTexels).
void get_render(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1];
  const JobRecord job = must_get(ctx, id, caller(ctx, req));
  const std::string name =
      req.has_param("method") ? req.get_param_value("method") : "shadowed_normal";
  const auto method = render::method_from_name(name);
  if (!method)
    throw ApiError{422, "invalid_argument",
                   "method must be normal, bent_normal, rnm, shadowed_normal or ground_truth, "
                   "got '" +
                       name + "'",
                   "method"};
  const double elevation = query_number(req, "elevation", kPreviewElevationDeg);
  const double azimuth = query_number(req, "azimuth", kPreviewAzimuthDeg);
  if (!(elevation >= 0.0 && elevation <= 90.0))
    throw ApiError{422, "invalid_argument", "elevation must be 0-90 degrees", "elevation"};
  if (*method == render::Method::ground_truth) {
    // The size from the record, before anything is decoded.
    const std::int64_t w = job.input.value("width", std::int64_t{0}),
                       h = job.input.value("height", std::int64_t{0});
    if (w * h > kGroundTruthMaxTexels)
      throw ApiError{413, "too_large",
                     "the ground truth is rendered for maps of at most 512 x 512 texels (" +
                         std::to_string(kGroundTruthMaxTexels) + "); this one is " +
                         std::to_string(w) + " x " + std::to_string(h),
                     "method"};
    const RenderSlot slot(ctx);
    const auto request =
        job_pipeline_request(ctx.options.data_dir, job, ctx.options.max_pixels, job.attempts);
    const HeightField field = read_request_height(request);
    return send_png(
        res, render_ground_truth(field, request.spec, elevation, azimuth, kGroundTruthReachWidths));
  }
  require_succeeded(job, "renders");
  std::optional<std::filesystem::path> dir;
  for (MapKind kind : render_inputs(*method)) {
    const std::string file = listed_map(job, map_name(kind)).first;
    if (file.empty())
      throw ApiError{
          404, "not_found",
          "job " + id + " has no map '" + map_name(kind) + "': the " + name + " render reads it",
          "method"};
    dir = output_path(ctx.options.data_dir, id, job.attempts, file).parent_path();
  }
  const RenderSlot slot(ctx);
  send_png(res, render_map_files(*dir, *method, elevation, azimuth));
}

}  // namespace hbake::service
