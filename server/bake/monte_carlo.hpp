// Monte-Carlo ray caster (METHOD 6): an estimate of c and ao at a texel that does not use
// horizons at all. Cosine-distributed rays about N from the surface point at the texel centre;
// each ray is tested for an exact intersection with the bilinear height surface, cell by cell.
// c = (3/2) E[V omega], ao = E[V]; fixed seeds make it deterministic.
#pragma once

#include <array>
#include <cstdint>
#include <functional>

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

// The cosine-distributed rays about N from the surface point at texel (col,row) that the
// bounce estimates below use (the same rays for the same seed): hit(qx, qy) is called for each
// ray that meets the surface, q its exact first hit on the bilinear surface in texel
// coordinates (x = column, y = row; not wrapped); rays that escape are not reported. A ray
// blocked beyond the search cap reports the texel itself. Callers divide by `rays`.
void trace_hits(const HeightField& field, const reference::Options& options, int col, int row,
                int rays, std::uint64_t seed, const std::function<void(double qx, double qy)>& hit);

// METHOD 7's one bounce without horizons, the independent check of the bounce pass: the term
// (rho / pi) int_occluded f(q(omega)) (omega . N) d omega with cosine-distributed rays about N,
// q(omega) the exact first hit of each blocked ray on the bilinear surface (not a slice's
// horizon point), f = c0_at (shadowed_normal, tangent frame) and ao0_at at q in texel
// coordinates (x = column, y = row; the caller's lookup of the bounce-0 maps). Returns the
// term for c in shadowed_normal and for ao in ao, with standard errors. Rays that sink into a
// wrap map without climbing have no hit point: Error(internal).
Estimate bounce_term(const HeightField& field, const reference::Options& options, int col, int row,
                     int rays, std::uint64_t seed, double albedo,
                     const std::function<reference::Vec3(double x, double y)>& c0_at,
                     const std::function<double(double x, double y)>& ao0_at);

}  // namespace hbake::monte_carlo
