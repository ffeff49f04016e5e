"""Helpers shared by the peer scripts (benchmarks/*_peers.py); not a suite itself."""
import time


def best_of(fn, runs=3):
    """Best wall time of `runs` calls of fn() in seconds, and the last call's result."""
    best, out = 1e30, None
    for _ in range(runs):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out
