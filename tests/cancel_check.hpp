// Cancel in the middle of the horizon stage, from the progress callback (as the service's worker
// does), and check what the bake did after it against the engine's contract (engine.hpp):
// Error(canceled), in effect within one chunk, no maps.
#pragma once

#include <gtest/gtest.h>

#include <optional>
#include <string>
#include <vector>

#include "bake/engine.hpp"
#include "common/error.hpp"

namespace hbake::test {

struct CanceledBake {
  bool canceled = false;            // the token was set during the bake
  std::optional<std::size_t> maps;  // set when the bake returned (maps it returned)
  std::optional<ErrorCode> error;   // the code of the Error it threw
  std::string other_exception;      // what() of anything else it threw
  std::vector<BakeProgress> after;  // reports after the cancel
};

// The cancel point: the first horizon_integrate report past the stage's first one (its fraction
// has grown, so at least one chunk of horizon work is done and the bake is really under way).
class CancelPoint {
 public:
  bool reached(const BakeProgress& p) {
    if (p.stage != "horizon_integrate") return false;
    if (!start_) start_ = p.fraction;
    return p.fraction > *start_;
  }

 private:
  std::optional<double> start_;
};

inline CanceledBake cancel_during_horizons(Engine& engine, const HeightField& field,
                                           const BakeSpec& spec) {
  CanceledBake r;
  CancelToken token;
  CancelPoint point;
  auto progress = [&](const BakeProgress& p) {
    if (token.canceled()) {
      r.after.push_back(p);
    } else if (point.reached(p)) {
      token.cancel();
      r.canceled = true;
    }
  };
  try {
    r.maps = engine.bake(field, spec, progress, &token).maps.size();
  } catch (const Error& e) {
    r.error = e.code();
  } catch (const std::exception& e) {
    r.other_exception = e.what();
  }
  return r;
}

// Bakes `spec` once to completion (the map must have enough chunks that a cancel which did
// nothing would let many more reports through than `in_flight`), then again canceled at the
// cancel point: Error(canceled), no maps, and at most `in_flight` further reports, all of them
// the horizon stage's (the chunks already enqueued finishing).
inline void expect_cancel_within_a_chunk(Engine& engine, const HeightField& field,
                                         const BakeSpec& spec, int in_flight) {
  std::vector<BakeProgress> all;
  const BakeOutput full =
      engine.bake(field, spec, [&](const BakeProgress& p) { all.push_back(p); });
  CancelPoint point;
  std::size_t i = 0;
  while (i < all.size() && !point.reached(all[i])) ++i;
  ASSERT_LT(i, all.size()) << "no horizon_integrate report past the stage's first";
  const std::size_t uncanceled_after = all.size() - 1 - i;
  EXPECT_GE(full.chunks, 16) << "the map must have many chunks";
  ASSERT_GT(uncanceled_after, static_cast<std::size_t>(in_flight) + 2)
      << "too few reports after the cancel point for the bound to mean anything";

  const CanceledBake c = cancel_during_horizons(engine, field, spec);
  ASSERT_TRUE(c.canceled);
  EXPECT_FALSE(c.maps.has_value()) << "the bake returned " << c.maps.value_or(0) << " maps";
  EXPECT_EQ(c.other_exception, "");
  ASSERT_TRUE(c.error.has_value()) << "no hbake::Error";
  EXPECT_EQ(*c.error, ErrorCode::canceled);
  EXPECT_LE(c.after.size(), static_cast<std::size_t>(in_flight))
      << "of " << uncanceled_after << " reports an uncanceled bake makes after this point";
  for (const BakeProgress& p : c.after) EXPECT_EQ(p.stage, "horizon_integrate");
}

}  // namespace hbake::test
