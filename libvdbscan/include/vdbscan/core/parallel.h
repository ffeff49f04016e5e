// Thread count is passed in, never taken from a hidden global pool (STYLE.md, Ceres habit).
#pragma once

#include <tbb/task_arena.h>

#include <utility>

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

}  // namespace vdbscan
