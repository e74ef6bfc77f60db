// The march's local search bound (METHOD 9, bounded search): with every light of a scene at or
// above elevation e (slope s = tan e), an occluder at distance t from p matters only if it
// rises to H(p) + t s, so the search from p may end at T(p) = (H_max - H(p)) / s. A max-pyramid
// tightens it: if nothing within distance T rises above M, nothing beyond (M - H(p)) / s can
// matter either (inside the window, nothing reaches M + ...; outside it, the earlier bound
// holds), so T <- (M(T) - H(p)) / s is iterated from the global bound with M(T) the highest
// sample within T (+ the bilinear footprint) of p, read from sparse tables of square block
// maxima (4 lookups per query, conservative at the borders).
#pragma once

#include <vector>

namespace hbake {

// Per texel (row-major, dense width) the distance in texels beyond which no point of the
// bilinear surface H (texel units, row-major) rises to H(p) + t slope. wrap: the tiled surface
// (windows modulo the size), else clamp (windows clipped to the map). slope > 0.
std::vector<float> local_search_limits(const std::vector<float>& heights, int width, int height,
                                       bool wrap, double slope);

}  // namespace hbake
