// Threads and the one progress-aware parallel loop of the library (STYLE.md habits 4 and 6).
//
// Thread counts are passed in (an Options struct's `parallelism` field), never taken from a
// hidden global pool. Every loop over independent items (slices, blocks, views, point ranges)
// goes through parallelFor / parallelForChunks: they run serially, in order, when the
// parallelism is serial; they report progress once per chunk; they stop taking new chunks
// when the Progress asks to cancel and then throw Cancelled.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <utility>

#include "vdbscan/core/error.h"
#include "vdbscan/core/progress.h"

namespace vdbscan {

/// How an entry point may use threads. `threads <= 0` means all cores; 1 means serial.
struct Parallelism {
  int threads = 0;
  bool serial() const { return threads == 1; }
};

/// Number of hardware threads TBB sees.
int hardwareThreads();

/// Runs `f` inside a TBB arena of `par.threads` threads (all cores when <= 0), so that every
/// tbb::parallel_for inside it uses at most that many.
template <typename F>
decltype(auto) runWithThreads(const Parallelism& par, F&& f) {
  if (par.threads <= 0) return std::forward<F>(f)();
  tbb::task_arena arena(par.threads);
  return arena.execute(std::forward<F>(f));
}

/// Where a loop's progress goes: the loop reports fractions from `from` to `to` of the current
/// stage of `progress` (nullptr: no reporting, never cancelled).
struct LoopProgress {
  Progress* progress = nullptr;
  double from = 0.0;
  double to = 1.0;
};

/// Calls `body(lo, hi)` for consecutive chunks [lo, hi) of [begin, end), at most `chunk` items
/// each (chunk >= 1), on up to `parallelism.threads` threads; serially and in order when the
/// parallelism is serial. Progress is reported after each chunk, in proportion to the items
/// done. When the progress asks to stop, no further chunk starts, running ones finish, and
/// Cancelled is thrown. An exception from `body` propagates (TBB cancels the other chunks).
/// Chunks are the unit of work: a body that keeps per-chunk scratch gets the same chunks in
/// both modes, so results that depend only on the chunk layout are thread-count independent.
template <typename Body>
void parallelForChunks(std::int64_t begin, std::int64_t end, std::int64_t chunk,
                       const Parallelism& parallelism, const LoopProgress& lp, Body&& body) {
  if (end <= begin) return;
  chunk = std::max<std::int64_t>(1, chunk);
  const std::int64_t chunks = (end - begin + chunk - 1) / chunk;
  std::atomic<std::int64_t> done{0};
  std::atomic<bool> stop{false};
  auto run = [&](std::int64_t c) {
    if (stop.load(std::memory_order_relaxed)) return;
    const std::int64_t lo = begin + c * chunk;
    const std::int64_t hi = std::min(end, lo + chunk);
    body(lo, hi);
    const std::int64_t d = done.fetch_add(hi - lo) + (hi - lo);
    if (lp.progress && !lp.progress->update(lp.from + (lp.to - lp.from) * double(d) / double(end - begin))) {
      stop.store(true);
    }
  };
  if (parallelism.serial() || chunks == 1) {
    if (lp.progress && lp.progress->cancelRequested()) throw Cancelled();
    for (std::int64_t c = 0; c < chunks && !stop.load(); ++c) run(c);
  } else {
    runWithThreads(parallelism, [&] {
      tbb::parallel_for(tbb::blocked_range<std::int64_t>(0, chunks, 1),
                        [&](const tbb::blocked_range<std::int64_t>& r) {
                          for (std::int64_t c = r.begin(); c != r.end(); ++c) run(c);
                        });
    });
  }
  if (stop.load() || (lp.progress && lp.progress->cancelRequested())) throw Cancelled();
}

/// Calls `body(i)` for every i in [begin, end); chunks of `chunk` items (see parallelForChunks).
template <typename Body>
void parallelFor(std::int64_t begin, std::int64_t end, const Parallelism& parallelism, const LoopProgress& lp,
                 Body&& body, std::int64_t chunk = 1) {
  parallelForChunks(begin, end, chunk, parallelism, lp, [&](std::int64_t lo, std::int64_t hi) {
    for (std::int64_t i = lo; i < hi; ++i) body(i);
  });
}

}  // namespace vdbscan
