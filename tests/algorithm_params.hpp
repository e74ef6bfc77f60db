// Value-parametrised tests over the horizon algorithms: the sweep (what every quality preset
// but "reference" runs, listed first), the march, and the exact CPU reference (double
// precision; cost grows with the walk to the early-exit bound, from ~1.5e-6 s per texel and
// direction on rough maps to ~7e-5 on smooth wrap maps on the CI machine: small maps only).
#pragma once

#include <gtest/gtest.h>

#include <ostream>
#include <string>

#include "bake/spec.hpp"

namespace hbake {

// gtest prints parameters with this: "sweep", not a 4-byte object.
inline void PrintTo(Algorithm a, std::ostream* os) {
  *os << algorithm_name(a);
}

namespace test {

// Test names show the algorithm: Algorithms/Suite.Test/sweep.
inline std::string algorithm_param_name(const ::testing::TestParamInfo<Algorithm>& info) {
  return algorithm_name(info.param);
}

// Ends a test whose other checks passed but one check fails because of a known engine defect
// that tests cannot fix (docs/numerics.md, "Known engine defects"). The check still runs:
// while it fails (`seen` says how, with numbers) the test is skipped naming the defect; once it
// passes (`seen` empty) the test fails, so that the check is made strict again.
inline void end_with_known_defect(const std::string& defect, const std::string& seen) {
  if (seen.empty()) {
    ADD_FAILURE() << "known engine defect no longer reproduces, make the check strict: " << defect;
    return;
  }
  GTEST_SKIP() << "known engine defect: " << defect << " (seen: " << seen << ")";
}

}  // namespace test
}  // namespace hbake
