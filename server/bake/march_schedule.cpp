#include "bake/march_schedule.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace hbake {

StepSchedule step_schedule(double range, int steps) {
  if (range <= steps) return {range / steps, 1.0};
  // f(r) = (r^steps - 1) / (r - 1) grows with r; bisect in the log domain to avoid overflow.
  auto reach = [steps](double r) {
    const double log_pow = steps * std::log(r);
    if (log_pow > 700.0) return std::numeric_limits<double>::infinity();
    return std::expm1(log_pow) / (r - 1.0);
  };
  double lo = 1.0 + 1e-12, hi = std::max(2.0, range);
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (reach(mid) < range ? lo : hi) = mid;
  }
  return {1.0, 0.5 * (lo + hi)};
}

double march_range(int width, int height, Borders borders, std::optional<double> radius_texels,
                   double cos_phi, double sin_phi) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  if (borders == Borders::wrap)
    return radius_texels ? *radius_texels : 2.0 * std::max(width, height);
  const double ax = std::abs(cos_phi) > 1e-12 ? (width - 1) / std::abs(cos_phi) : inf;
  const double ay = std::abs(sin_phi) > 1e-12 ? (height - 1) / std::abs(sin_phi) : inf;
  double chord = std::min(ax, ay);
  if (radius_texels) chord = std::min(chord, *radius_texels);
  // A map one texel across in this azimuth has no samples: any positive range ends at once.
  return std::max(chord, 1.0);
}

std::vector<HbDirection> march_directions(int count, double phase, int width, int height,
                                          Borders borders, std::optional<double> radius_texels,
                                          int steps) {
  std::vector<HbDirection> dirs;
  dirs.reserve(static_cast<std::size_t>(count));
  for (int k = 0; k < count; ++k) {
    const double phi = 2.0 * std::numbers::pi * (k + phase) / count;
    const double c = std::cos(phi), s = std::sin(phi);
    const StepSchedule sched =
        step_schedule(march_range(width, height, borders, radius_texels, c, s), steps);
    dirs.push_back({static_cast<float>(c), static_cast<float>(s),
                    static_cast<float>(sched.first_step), static_cast<float>(sched.growth)});
  }
  return dirs;
}

}  // namespace hbake
