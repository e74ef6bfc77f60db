// The bake spec's data: what parse_spec (spec.hpp) fills and everything downstream reads, the
// map table included (maps.hpp takes a SpecData, so it needs nothing of the parser). Defaults
// are those of a spec built in code: the production preset's.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "bake/map_kind.hpp"
#include "bake/scene.hpp"
#include "common/height_field.hpp"
#include "io/map_writer.hpp"
#include "spec/spec_params.hpp"

namespace hbake {

using spec::SpecParams;

// The enums below are in the order of their field's choices in the spec table.
enum class Quality { draft, production, reference, custom };
// march: the device kernel. exact: the CPU double-precision reference (exact horizons).
// sweep: exact horizons at unlimited range on the device (line sweep, horizon_sweep.cl).
enum class Algorithm { march, sweep, exact };
enum class BentWeighting { cosine, uniform };

// Defaults of a struct built in code: the production preset's (the sweep), what users get;
// parse_spec starts from the spec's quality preset. steps apply when a spec switches to the march.
struct HorizonSettings {
  Algorithm algorithm = Algorithm::sweep;
  int directions = 32;  // azimuths for the integration
  int steps = 64;       // march samples per direction
  // Search radius as a fraction of the texture width (like depth): resolution independent.
  std::optional<double> max_distance;
  int map_azimuths = 8;  // channels of the horizon map
};

struct FormatSettings {
  io::FileFormat file = io::FileFormat::exr;
  io::PixelType type = io::PixelType::half;
  bool normal_y_down = false;    // "-Y" (DirectX, Unreal): y flipped at output only
  bool offset_encoding = false;  // "offset": vector maps stored as 0.5 v + 0.5 (EXR too)
  // EXR: "auto" (default) PIZ for maps of several channels, ZIP for one (map_file.cpp
  // exr_compression; measured per map in docs/encode-benchmarks.md), else none|zip|zips|piz.
  std::string compression = "auto";
};

struct SpecData {
  std::vector<MapKind> outputs{MapKind::shadowed_normal, MapKind::ao, MapKind::normal};
  double depth = 0.05;  // height 1.0 = depth x texture width
  Borders borders = Borders::wrap;
  Quality quality = Quality::production;
  HorizonSettings horizon;
  BentWeighting bent_weighting = BentWeighting::cosine;
  // rnm: self-shadowed weights (METHOD 5) or the classic unshadowed ones, max(0, N.b_i).
  bool rnm_shadowed = true;
  // Map parameters (curvature.radius, ...): the fields of the spec table (server/spec) that
  // only a map's own code reads, by key; every one present, with its default when not given.
  SpecParams params;
  // Also write preview.png: the maps side by side and a lit render (bake/preview.hpp).
  bool preview = false;
  FormatSettings format;
  std::string channel = "auto";  // which channel of the height image (io::ReadOptions)
  int priority = 50;
  std::string device = "any";
  // The lights the maps will see (METHOD 9); none: the whole hemisphere, the seed's projection.
  std::optional<Scene> scene;

  bool wants(MapKind kind) const;
  // shadowed_normal is fitted over the scene's light domain (not the seed's hemisphere).
  bool uses_scene_projection() const;
};

}  // namespace hbake
