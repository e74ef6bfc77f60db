#include "bake/search_bound.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "common/error.hpp"

namespace hbake {
namespace {

// Sparse tables of square block maxima: level L holds, at (x, y), the highest sample of the
// 2^L x 2^L block starting there (wrap: modulo the size; clamp: blocks that would cross the far
// border are not queried).
class BlockMax {
 public:
  BlockMax(const std::vector<float>& h, int w, int hh, bool wrap, int levels)
      : w_(w), h_(hh), wrap_(wrap) {
    tables_.push_back(h);
    for (int l = 1; l < levels; ++l) {
      const std::vector<float>& prev = tables_.back();
      const int half = 1 << (l - 1);
      std::vector<float> next(prev.size());
      for (int y = 0; y < h_; ++y)
        for (int x = 0; x < w_; ++x) {
          const int x1 = wrap_ ? (x + half) % w_ : std::min(x + half, w_ - 1);
          const int y1 = wrap_ ? (y + half) % h_ : std::min(y + half, h_ - 1);
          next[index(x, y)] = std::max(
              {prev[index(x, y)], prev[index(x1, y)], prev[index(x, y1)], prev[index(x1, y1)]});
        }
      tables_.push_back(std::move(next));
    }
  }
  int levels() const { return static_cast<int>(tables_.size()); }

  // The highest sample within Chebyshev radius r of (x, y), or an upper bound of it; +inf when
  // the window needs a larger block than the tables hold (the caller keeps its bound).
  float around(int x, int y, int r) const {
    const int n = 2 * r + 1;  // window side
    int l = 0;
    while ((2 << l) <= n) ++l;  // 2^l <= n < 2^(l+1)
    if (l >= levels()) return INFINITY;
    const int s = 1 << l;
    const std::vector<float>& t = tables_[static_cast<std::size_t>(l)];
    int x0 = x - r, y0 = y - r, x1 = x + r + 1 - s, y1 = y + r + 1 - s;
    if (wrap_) {
      auto mod = [](int v, int m) { return ((v % m) + m) % m; };
      x0 = mod(x0, w_), x1 = mod(x1, w_), y0 = mod(y0, h_), y1 = mod(y1, h_);
    } else {
      // Clipped to the map; a block wider than the clipped window still covers it.
      auto clip = [](int v, int size, int block) {
        return std::clamp(v, 0, std::max(0, size - block));
      };
      x0 = clip(x0, w_, s), x1 = clip(x1, w_, s), y0 = clip(y0, h_, s), y1 = clip(y1, h_, s);
    }
    return std::max({t[index(x0, y0)], t[index(x1, y0)], t[index(x0, y1)], t[index(x1, y1)]});
  }

 private:
  std::size_t index(int x, int y) const {
    return static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(x);
  }
  int w_, h_;
  bool wrap_;
  std::vector<std::vector<float>> tables_;
};

}  // namespace

std::vector<float> local_search_limits(const std::vector<float>& heights, int width, int height,
                                       bool wrap, double slope) {
  if (width <= 0 || height <= 0 || heights.size() != static_cast<std::size_t>(width) * height ||
      !(slope > 0.0))
    throw Error(ErrorCode::internal, "local_search_limits: bad arguments");
  const double top = *std::max_element(heights.begin(), heights.end());
  // Blocks up to the map's smaller side (wrap: a window as wide as the map is the whole map;
  // clamp: a clipped window is covered by one block of at most that side).
  int levels = 1;
  while ((2 << (levels - 1)) <= std::min(width, height) && levels < 12) ++levels;
  const BlockMax blocks(heights, width, height, wrap, levels);
  std::vector<float> out(heights.size());
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width + x;
      const double h0 = heights[i];
      double limit = (top - h0) / slope;
      for (int pass = 0; pass < 6; ++pass) {
        // A sample at distance <= limit lies in a cell whose corners are within
        // ceil(limit) + 1 texels of p (Chebyshev).
        const double r = std::ceil(limit) + 1.0;
        if (r > 2.0 * std::max(width, height)) break;
        const float m = blocks.around(x, y, static_cast<int>(r));
        if (!std::isfinite(m)) break;
        const double next = (static_cast<double>(m) - h0) / slope;
        if (!(next < limit)) break;
        limit = next;
      }
      // Rounded up so that float never cuts a sample the bound keeps.
      out[i] = std::nextafter(static_cast<float>(std::max(limit, 0.0)), INFINITY);
    }
  return out;
}

}  // namespace hbake
