// The Range rules of the file routes (server/service/byte_ranges.hpp) on their own: RFC 9110 14
// with one range served, several answered whole, and 416 for an invalid or unsatisfiable set.
#include "service/byte_ranges.hpp"

#include <gtest/gtest.h>

#include <string>

namespace hbake::service {
namespace {

using Kind = RangeAnswer::Kind;

TEST(ByteRanges, OneSatisfiableRangeIsPartial) {
  struct Case {
    const char* range;
    std::uint64_t first, length;
  };
  for (const Case& c :
       {Case{"bytes=0-9", 0, 10}, Case{"bytes=0-0", 0, 1}, Case{"bytes=990-", 990, 10},
        Case{"bytes=995-5000", 995, 5}, Case{"bytes=-1", 999, 1}, Case{"bytes=-1000", 0, 1000},
        Case{"bytes=-5000", 0, 1000}, Case{"bytes=0-", 0, 1000}, Case{"Bytes=1-2", 1, 2},
        Case{" bytes=1-2 ", 1, 2}, Case{"bytes=,1-2,", 1, 2},
        Case{"bytes=5-99999999999999999999999999", 5, 995}}) {
    const RangeAnswer a = answer_range(c.range, 1000);
    EXPECT_EQ(a.kind, Kind::partial) << c.range;
    EXPECT_EQ(a.first, c.first) << c.range;
    EXPECT_EQ(a.length, c.length) << c.range;
  }
  EXPECT_EQ(content_range(answer_range("bytes=10-19", 1000), 1000), "bytes 10-19/1000");
}

TEST(ByteRanges, NoRangeAnotherUnitOrSeveralRangesAreTheWholeFile) {
  for (const char* range : {"", "  ", "items=0-5", "garbage", "bytes=0-9,100-", "bytes=0-,0-",
                            "bytes=0-5,2-3", "bytes=5000-6000,7000-", "bytes=-5,0-4"})
    EXPECT_EQ(answer_range(range, 1000).kind, Kind::whole) << range;
}

TEST(ByteRanges, InvalidOrUnsatisfiableSetsAre416) {
  for (const char* range :
       {"bytes=1000-", "bytes=1000-1001", "bytes=99999999999999999999999999-", "bytes=-0",
        "bytes=5-2", "bytes=abc", "bytes=", "bytes=,", "bytes=1-2-3", "bytes=0 - 5", "bytes=0-5x",
        "bytes=0-1,x", "bytes=+1-2", "bytes=--5", "bytes=0-1,5-2"}) {
    const RangeAnswer a = answer_range(range, 1000);
    EXPECT_EQ(a.kind, Kind::unsatisfiable) << range;
    EXPECT_FALSE(a.reason.empty()) << range;
    EXPECT_EQ(content_range(a, 1000), "bytes */1000");
  }
  // An empty file has no byte to ask for.
  EXPECT_EQ(answer_range("bytes=0-", 0).kind, Kind::unsatisfiable);
  EXPECT_EQ(answer_range("bytes=-5", 0).kind, Kind::unsatisfiable);
  EXPECT_EQ(answer_range("", 0).kind, Kind::whole);
}

}  // namespace
}  // namespace hbake::service
