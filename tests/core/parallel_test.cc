// core/parallel.h: every index exactly once whatever the thread count, the first exception
// rethrown on the caller after the workers joined, and the progress callback ending at n.
#include "core/parallel.h"

#include <atomic>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace rcvs {
namespace {

TEST(ParallelFor, RunsEveryIndexOnceForAnyThreadCount) {
  for (int threads : {1, 2, 7, 64}) {
    std::vector<int> hits(1000, 0);
    ParallelFor(1000, threads, [&](int i) { ++hits[i]; });
    for (int i = 0; i < 1000; ++i) ASSERT_EQ(hits[i], 1) << "threads " << threads << " index " << i;
  }
  int calls = 0;
  ParallelFor(0, 4, [&](int) { ++calls; });
  EXPECT_EQ(calls, 0);
}

TEST(ParallelFor, RethrowsTheFirstExceptionAndStopsHandingOutWork) {
  std::atomic<int> started{0};
  EXPECT_THROW(ParallelFor(100000, 2,
                           [&](int i) {
                             ++started;
                             if (i == 10) throw std::invalid_argument("sample 10 is bad");
                           }),
               std::invalid_argument);
  EXPECT_LT(started.load(), 100000) << "work stops after the first failure";
  try {
    ParallelFor(5, 1, [](int i) {
      if (i >= 2) throw std::runtime_error("first " + std::to_string(i));
    });
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "first 2");  // one thread: the first failure in index order
  }
}

TEST(ParallelFor, ProgressEndsAtN) {
  std::vector<int> seen;
  ParallelFor(
      50, 2, [](int) {}, [&](int done) { seen.push_back(done); });
  ASSERT_FALSE(seen.empty());
  EXPECT_EQ(seen.back(), 50);
  for (size_t i = 1; i < seen.size(); ++i) EXPECT_LE(seen[i - 1], seen[i]);
}

}  // namespace
}  // namespace rcvs
