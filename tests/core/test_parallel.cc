#include "vdbscan/core/parallel.h"

#include <gtest/gtest.h>

#include <tbb/parallel_for.h>

#include <atomic>

namespace vdbscan {
namespace {

TEST(Parallel, ArenaLimitsTheThreadsAndReturnsTheValue) {
  EXPECT_EQ(runWithThreads(Parallelism{1}, [] { return tbb::this_task_arena::max_concurrency(); }), 1);
  EXPECT_EQ(runWithThreads(Parallelism{2}, [] { return tbb::this_task_arena::max_concurrency(); }), 2);
  EXPECT_EQ(runWithThreads(Parallelism{0}, [] { return tbb::this_task_arena::max_concurrency(); }), hardwareThreads());
  EXPECT_TRUE(Parallelism{1}.serial());
  EXPECT_FALSE(Parallelism{0}.serial());
  // Work inside the arena runs to completion and sees every index once.
  std::atomic<long> sum{0};
  runWithThreads(Parallelism{1}, [&] { tbb::parallel_for(0, 1000, [&](int i) { sum += i; }); });
  EXPECT_EQ(sum.load(), 999L * 1000 / 2);
}

}  // namespace
}  // namespace vdbscan
