// A service job's file against the one-shot bake of the same input and spec: the same pixels
// under the same header, but for the job's id (hbake:job), which a one-shot bake has not.
#pragma once

#include <gtest/gtest.h>

#include <span>
#include <string>

#include "common/height_field.hpp"
#include "io/map_writer.hpp"

namespace hbake::test {

inline void expect_served_as_baked_alone(const std::string& served, const std::string& alone,
                                         const std::string& name, const std::string& job_id) {
  const auto decoded = [&name](const std::string& bytes) {
    return io::decode_map(std::as_bytes(std::span(bytes.data(), bytes.size())), name);
  };
  MapImage s = decoded(served);
  const MapImage a = decoded(alone);
  EXPECT_EQ(s.channel_names, a.channel_names) << name;
  EXPECT_EQ(s.pixels, a.pixels) << name;
  EXPECT_EQ(s.attributes["hbake:job"], job_id) << name;
  EXPECT_EQ(a.attributes.count("hbake:job"), 0u) << name;
  s.attributes.erase("hbake:job");
  EXPECT_EQ(s.attributes, a.attributes) << name;
}

}  // namespace hbake::test
