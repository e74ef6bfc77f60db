// Valve's radiosity-normal-map basis (METHOD 5; Source SDK bumpvects.h) in the tangent frame, the
// one definition the CPU reference, the renders, the engine's finalize constants and (through
// rnm_basis_options) the kernels all use:
//   b0 = (sqrt(2/3), 0, 1/sqrt(3)), b1 = (-1/sqrt(6), 1/sqrt(2), 1/sqrt(3)), b2 = (b1.x, -b1.y,
//   b1.z).
#pragma once

#include <array>
#include <cstdio>
#include <string>

namespace hbake {

using RnmVec = std::array<double, 3>;

inline constexpr double kRnmB0x = 0.816496580927726032732;    // sqrt(2/3)
inline constexpr double kRnmB12x = -0.408248290463863016366;  // -1/sqrt(6)
inline constexpr double kRnmB1y = 0.707106781186547524401;    // 1/sqrt(2)
inline constexpr double kRnmBz = 0.577350269189625764509;     // 1/sqrt(3)

inline constexpr std::array<RnmVec, 3> kRnmBasis = {RnmVec{kRnmB0x, 0.0, kRnmBz},
                                                    RnmVec{kRnmB12x, kRnmB1y, kRnmBz},
                                                    RnmVec{kRnmB12x, -kRnmB1y, kRnmBz}};

// " -DRNM_B0X=... -DRNM_B12X=... -DRNM_B1Y=... -DRNM_BZ=..." (float literals, 9 digits) for the
// kernels (common.cl requires them).
inline std::string rnm_basis_options() {
  std::string o;
  const std::pair<const char*, double> defs[] = {
      {"RNM_B0X", kRnmB0x}, {"RNM_B12X", kRnmB12x}, {"RNM_B1Y", kRnmB1y}, {"RNM_BZ", kRnmBz}};
  for (const auto& [name, v] : defs) {
    char buf[64];
    std::snprintf(buf, sizeof buf, " -D%s=%.9ef", name, v);
    o += buf;
  }
  return o;
}

}  // namespace hbake
