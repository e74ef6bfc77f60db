// The map table: one descriptor per output map, the only place that knows a map's name, its
// channels, how its values are stored in a file, which slice integrals it needs, which kernel
// writes it and what it costs. The spec, planner, engine, finalize options, writer, preview,
// cost model, HTTP routes, download conversion and the OpenAPI enum all read this table. Adding
// a map is its enum value (map_kind.hpp), its row (and reference) in maps.cpp, its kernel, and a
// row in the spec's field table for each parameter it has (server/spec): `cavity` touched those
// four files (docs/architecture.md "Map table").
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "bake/map_kind.hpp"
#include "common/height_field.hpp"
#include "shared/hbake_params.h"

namespace hbake {

struct SpecData;

// How a map's values are stored where a file (or format.encoding "offset") cannot hold signed
// floats: 16-bit PNG/TIFF always, EXR on request.
enum class MapEncoding {
  unit,           // values in [0, 1], stored as they are (ao, rnm weights)
  signed_unit,    // values in [-1, 1] (vectors, sines): 0.5 v + 0.5
  signed_scaled,  // unbounded signed scalar: 0.5 + 0.5 v / v_max, v_max = max |v| in the header
};

// Where a map's values come from on the device.
enum class MapSource {
  finalize,  // finalize.cl, from the normals and the accumulated slice integrals
  horizons,  // the job's horizon pass, one channel per azimuth
  surface,   // its own kernel over the heights (surface_kernel), e.g. curvature
  lights,    // the horizon pass toward each fixed light of the scene (shadow)
};

// The slice integrals the horizon pass accumulates (integrate.cl), with their planes per texel.
// scene_c: the scene-aware projection's band-weighted occluded integrals (METHOD 9).
enum class Accumulator { c, ao, bent_uniform, rnm, scene_c };
struct AccumulatorInfo {
  Accumulator id;
  const char* name;  // as a stored plan names it (plan_json.hpp)
  int bit;           // its bit of HbGrid.accumulate (HB_ACC_C, ...)
  int planes;        // float planes per texel (HB_ACC_*_PLANES)
};
const std::vector<AccumulatorInfo>& accumulator_table();
const AccumulatorInfo& accumulator_info(Accumulator a);

// A surface map's kernel: `kernel(HbGrid, heights, HbSurfaceParams, out)` in `file`, one
// work-item per texel, out interleaved with dense rows.
struct SurfaceKernel {
  const char* file;  // "curvature.cl"
  const char* entry;
  HbSurfaceParams (*params)(const SpecData& spec, int width, int height);
  // The same map in double precision on the CPU (the exact path, and the kernel's reference).
  // field: heights as read; out: width x height x channels, interleaved.
  void (*reference)(const HeightField& field, const SpecData& spec, float* out);
  double seconds_per_texel;  // cost model, reference machine, per window sample
  int (*samples_per_texel)(const SpecData& spec);
};

struct MapDescriptor {
  MapKind kind;
  const char* name;     // as in the spec, the file name and the URL
  const char* summary;  // one line for docs and --help
  MapSource source;
  MapEncoding encoding;
  // Channel names for this spec (the horizon map's count is the spec's map_azimuths).
  std::vector<std::string> (*channels)(const SpecData& spec);
  // The slice integrals it needs from the horizon pass (none: no horizon pass for it).
  std::vector<Accumulator> (*accumulators)(const SpecData& spec);
  bool needs_normals;
  // finalize maps: its bit of HbGrid.outputs, which makes finalize.cl write it (HB_OUT_AO).
  int (*finalize_bit)(const SpecData& spec);
  // finalize maps: the y component flips with normal_y "-Y" (vector maps).
  bool y_is_vector;
  const SurfaceKernel* surface;  // surface maps only
  // signed_scaled maps: the header attribute that carries v_max ("hbake:k_max").
  const char* scale_attribute;
};

// Every map, in a fixed order (finalize.cl's output arguments follow it).
const std::vector<MapDescriptor>& map_table();
const MapDescriptor& map_info(MapKind kind);
const MapDescriptor* find_map(std::string_view name);
const char* map_name(MapKind kind);
std::vector<std::string> map_names();  // in table order, for enums and messages

// The maps of `produced` in the order spec.outputs lists them (others dropped).
std::vector<MapImage> in_spec_order(const SpecData& spec, std::vector<MapImage> produced);

// A zero-filled map of this kind and size with the descriptor's channels.
MapImage make_map(MapKind kind, const SpecData& spec, int width, int height);

// Shadow map channel i: fixed light i of the scene, in the order listed: s00, s01, ...
std::vector<std::string> shadow_channel_names(int lights);
// Horizon map channel j: azimuth 360 j / K degrees; names zero-padded so that the sorted order
// (EXR sorts channels by name) is azimuth order: h00, h01, ..., h31.
std::vector<std::string> horizon_channel_names(int azimuths);

// The values as a file stores them (MapEncoding), with the header attributes that describe
// them: for maps with signed values "hbake:encoding" (signed | offset; unit maps have none:
// their values are stored as they are) and, for signed_scaled maps, the descriptor's
// scale_attribute with v_max. `offset`: encode (16-bit files, or EXR with
// format.encoding "offset"); otherwise the values stay as baked.
MapImage to_file_values(const MapImage& baked, bool offset);
// The inverse, from a decoded file's values and header: the values as baked (quantised as the
// file stored them). Error(invalid_image) when the header lacks what the encoding needs.
MapImage from_file_values(const MapImage& decoded, MapKind kind);

// The preview colour of one texel: the encoding decides (unit as is, signed 0.5 v + 0.5,
// scaled 0.5 + 0.5 v / scale); maps with one or more than three channels show the first as grey.
void preview_rgb(MapEncoding encoding, const float* texel, int channels, double scale,
                 float rgb[3]);
// max |v| over a map (scale for signed_scaled maps; 1 where the map is all zero).
double max_abs_value(const MapImage& m);

}  // namespace hbake
