// Files of the same bake compared across jobs and with the one-shot bake: every file carries its
// job's id (hbake:job; a one-shot bake has none), so equal bakes are equal pixels and headers but
// for that attribute, no longer equal bytes.
#pragma once

#include <gtest/gtest.h>

#include <span>
#include <string>
#include <utility>

#include "common/height_field.hpp"
#include "io/map_writer.hpp"

namespace hbake::test {

// Two files of the same map: the same channels, pixels and header but for hbake:job, which is
// `job_a` in the first and `job_b` in the second ("": none).
inline void expect_same_map_but_job(const std::string& a, const std::string& b,
                                    const std::string& name, const std::string& job_a,
                                    const std::string& job_b) {
  const auto decoded = [&name](const std::string& bytes) {
    return io::decode_map(std::as_bytes(std::span(bytes.data(), bytes.size())), name);
  };
  MapImage ma = decoded(a), mb = decoded(b);
  EXPECT_EQ(ma.channel_names, mb.channel_names) << name;
  EXPECT_EQ(ma.pixels, mb.pixels) << name;
  for (auto [m, job] : {std::pair{&ma, &job_a}, std::pair{&mb, &job_b}}) {
    const auto it = m->attributes.find("hbake:job");
    EXPECT_EQ(it == m->attributes.end() ? std::string() : it->second, *job) << name;
    m->attributes.erase("hbake:job");
  }
  EXPECT_EQ(ma.attributes, mb.attributes) << name;
}

inline void expect_served_as_baked_alone(const std::string& served, const std::string& alone,
                                         const std::string& name, const std::string& job_id) {
  expect_same_map_but_job(served, alone, name, job_id, "");
}

}  // namespace hbake::test
