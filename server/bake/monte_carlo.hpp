// Monte-Carlo ray caster (METHOD 6): an estimate of c and ao at a texel that does not use
// horizons at all. Cosine-distributed rays about N from the surface point at the texel centre;
// each ray is tested for an exact intersection with the bilinear height surface, cell by cell.
// c = (3/2) E[V omega], ao = E[V]; fixed seeds make it deterministic.
#pragma once

#include <array>
#include <cstdint>

#include "bake/reference.hpp"

namespace hbake::monte_carlo {

struct Estimate {
  reference::Vec3 shadowed_normal;
  double ao = 0.0;
  reference::Vec3 shadowed_normal_stderr;  // standard error per component
  double ao_stderr = 0.0;
};

// Uses options.borders, options.depth, options.max_distance (options.directions is ignored).
Estimate estimate_texel(const HeightField& field, const reference::Options& options, int col,
                        int row, int rays, std::uint64_t seed);

// True when the ray from the surface point at texel (col,row) toward unit direction `omega`
// (tangent space) meets the surface before leaving the search range.
bool ray_blocked(const HeightField& field, const reference::Options& options, int col, int row,
                 const reference::Vec3& omega);

}  // namespace hbake::monte_carlo
