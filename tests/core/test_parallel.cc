#include <gtest/gtest.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <mutex>
#include <thread>
#include <vector>

#include "vdbscan/core/error.h"
#include "vdbscan/core/parallel.h"

namespace vdbscan {
namespace {

TEST(Parallel, ArenaLimitsTheThreadsAndReturnsTheValue) {
  EXPECT_EQ(runWithThreads(Parallelism{1}, [] { return tbb::this_task_arena::max_concurrency(); }), 1);
  EXPECT_EQ(runWithThreads(Parallelism{2}, [] { return tbb::this_task_arena::max_concurrency(); }), 2);
  EXPECT_EQ(runWithThreads(Parallelism{0}, [] { return tbb::this_task_arena::max_concurrency(); }),
            hardwareThreads());
  EXPECT_TRUE(Parallelism{1}.serial());
  EXPECT_FALSE(Parallelism{0}.serial());
  // Work inside the arena runs to completion and sees every index once.
  std::atomic<long> sum{0};
  runWithThreads(Parallelism{1}, [&] { tbb::parallel_for(0, 1000, [&](int i) { sum += i; }); });
  EXPECT_EQ(sum.load(), 999L * 1000 / 2);
}

// Records the fractions it is given and asks to stop once `stop_after` updates have come in.
class RecordingProgress : public Progress {
 public:
  explicit RecordingProgress(int stop_after = -1) : stop_after_(stop_after) {}
  bool update(double fraction) override {
    std::lock_guard<std::mutex> lock(mutex_);
    fractions.push_back(fraction);
    if (stop_after_ >= 0 && int(fractions.size()) >= stop_after_) requestCancel();
    return Progress::update(fraction);
  }
  std::vector<double> fractions;

 private:
  int stop_after_;
  std::mutex mutex_;
};

TEST(ParallelFor, VisitsEveryIndexOnceInBothModesAndReportsUpToOne) {
  for (int threads : {1, 2}) {
    std::vector<std::atomic<int>> hits(1003);
    RecordingProgress progress;
    parallelFor(
        0, 1003, Parallelism{threads}, {&progress, 0.5, 1.0}, [&](std::int64_t i) { ++hits[i]; }, 10);
    for (const auto& h : hits) ASSERT_EQ(h.load(), 1);
    ASSERT_EQ(progress.fractions.size(), 101u);  // one update per chunk of 10
    double last = 0;
    for (double f : progress.fractions) {
      EXPECT_GE(f, 0.5);
      EXPECT_LE(f, 1.0);
      last = std::max(last, f);
    }
    EXPECT_DOUBLE_EQ(last, 1.0);
  }
}

TEST(ParallelFor, SerialModeRunsChunksInOrderOnTheCallingThread) {
  std::vector<std::pair<std::int64_t, std::int64_t>> chunks;
  const auto caller = std::this_thread::get_id();
  bool same_thread = true;
  parallelForChunks(5, 27, 8, Parallelism{1}, {}, [&](std::int64_t lo, std::int64_t hi) {
    chunks.emplace_back(lo, hi);
    same_thread = same_thread && std::this_thread::get_id() == caller;
  });
  const std::vector<std::pair<std::int64_t, std::int64_t>> expected = {{5, 13}, {13, 21}, {21, 27}};
  EXPECT_EQ(chunks, expected);
  EXPECT_TRUE(same_thread);
  parallelForChunks(3, 3, 8, Parallelism{1}, {},
                    [&](std::int64_t, std::int64_t) { FAIL() << "empty range"; });
}

TEST(ParallelFor, CancellationStopsTakingChunksAndThrows) {
  for (int threads : {1, 2}) {
    RecordingProgress progress(3);
    std::atomic<int> chunks{0};
    EXPECT_THROW(parallelForChunks(0, 100000, 1, Parallelism{threads}, {&progress},
                                   [&](std::int64_t, std::int64_t) { ++chunks; }),
                 Cancelled);
    // Serially exactly three chunks ran; in parallel the running ones finish, no more start.
    if (threads == 1) {
      EXPECT_EQ(chunks.load(), 3);
    }
    EXPECT_LT(chunks.load(), 1000);
  }
  // Already cancelled: nothing runs.
  RecordingProgress cancelled;
  cancelled.requestCancel();
  int ran = 0;
  EXPECT_THROW(parallelFor(0, 10, Parallelism{1}, {&cancelled}, [&](std::int64_t) { ++ran; }), Cancelled);
  EXPECT_EQ(ran, 0);
}

TEST(ParallelFor, ExceptionsFromTheBodyPropagate) {
  for (int threads : {1, 2}) {
    EXPECT_THROW(parallelFor(0, 100, Parallelism{threads}, {},
                             [&](std::int64_t i) {
                               if (i == 37) throw InputError("item 37");
                             }),
                 InputError);
  }
}

}  // namespace
}  // namespace vdbscan
