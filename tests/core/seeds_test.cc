// StageSeed's table (core/seeds.h) and the project's hashes (core/hash.h).
#include <set>
#include <stdexcept>

#include <gtest/gtest.h>

#include "core/hash.h"
#include "core/seeds.h"

namespace rcvs {
namespace {

TEST(StageSeed, EveryStreamIsItsFormula) {
  for (const std::int64_t base : {0LL, 1LL, 42LL, 9007199254740991LL}) {
    const auto b = static_cast<std::uint64_t>(base);
    EXPECT_EQ(StageSeed(base, "render"), b);
    EXPECT_EQ(StageSeed(base, "dataset"), b);
    EXPECT_EQ(StageSeed(base, "synthesize"), b);
    EXPECT_EQ(StageSeed(base, "verify.gamma"), b);
    EXPECT_EQ(StageSeed(base, "train"), HashCounter(b, 0x7A41, 0) >> 11);
    EXPECT_LT(StageSeed(base, "train"), std::uint64_t{1} << 53);
    EXPECT_EQ(StageSeed(base, "synthesize.qmax"), b * 7919 + 17);
    EXPECT_EQ(StageSeed(base, "verify.model"), b + 101);
    EXPECT_EQ(StageSeed(base, "verify.vision"), b + 202);
    EXPECT_EQ(StageSeed(base, "verify.flights"), HashCounter(b, 0xF1167, 0) >> 11);
    const std::set<std::uint64_t> own = {b, StageSeed(base, "train"), StageSeed(base, "synthesize.qmax"),
                                         StageSeed(base, "verify.model"), StageSeed(base, "verify.vision"),
                                         StageSeed(base, "verify.flights"), DesignFlightSeed(base, 0),
                                         DesignFlightSeed(base, 1), DesignFlightSeed(base, 2)};
    EXPECT_EQ(own.size(), 9u) << "base " << base;
    EXPECT_EQ(DesignFlightSeed(base, 1), HashCounter(b, 0xDE516F, 1) >> 11);
  }
  EXPECT_THROW(StageSeed(1, "verify.modle"), std::invalid_argument);
}

TEST(Hash, Fnv1aAndTheCounterHashAreTheirPublishedValues) {
  // FNV-1a 64 test vectors (the offset basis, "a", "foobar").
  EXPECT_EQ(Fnv1a64(""), 0xcbf29ce484222325ull);
  EXPECT_EQ(Fnv1a64("a"), 0xaf63dc4c8601ec8cull);
  EXPECT_EQ(Fnv1a64("foobar"), 0x85944171f73967e8ull);
  // SplitMix64 from state 0: the first output of the reference generator.
  EXPECT_EQ(SplitMix64(0), 0xe220a8397b1dcdafull);
  // The counter hash is a function of its three words only, and each word matters.
  EXPECT_EQ(HashCounter(1, 2, 3), HashCounter(1, 2, 3));
  EXPECT_NE(HashCounter(1, 2, 3), HashCounter(2, 2, 3));
  EXPECT_NE(HashCounter(1, 2, 3), HashCounter(1, 3, 3));
  EXPECT_NE(HashCounter(1, 2, 3), HashCounter(1, 2, 4));
}

}  // namespace
}  // namespace rcvs
