"""progress= callables, cancellation, Ctrl-C, and the GIL released during long calls."""
import os
import signal
import threading
import time

import numpy as np
import pytest

import vdbscan


def big_sphere(n=96):
    c = (n - 1) / 2
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    return (np.sqrt((i - c) ** 2 + (j - c) ** 2 + (k - c) ** 2) - n / 3).astype(np.float32)


def test_progress_reports_fractions():
    seen = []
    vdbscan.mesh_volume(big_sphere(48), progress=lambda stage, f: seen.append((stage, f)))
    assert seen, "the mesher reports progress"
    assert all(0.0 <= f <= 1.0 for _, f in seen)


def test_returning_false_cancels():
    with pytest.raises(vdbscan.Cancelled):
        vdbscan.mesh_volume(big_sphere(48), threads=1, progress=lambda stage, f: False)


def test_an_exception_in_the_callable_propagates():
    def boom(stage, fraction):
        raise ZeroDivisionError("from the callback")

    with pytest.raises(ZeroDivisionError, match="from the callback"):
        vdbscan.mesh_volume(big_sphere(48), progress=boom)


def test_ctrl_c_stops_the_call_with_keyboard_interrupt():
    before = signal.getsignal(signal.SIGINT)

    def interrupt(stage, fraction):
        os.kill(os.getpid(), signal.SIGINT)  # what Ctrl-C sends
        return True

    with pytest.raises(KeyboardInterrupt):
        vdbscan.mesh_volume(big_sphere(48), threads=1, progress=interrupt)
    assert signal.getsignal(signal.SIGINT) is before  # Python's handler is back


def test_long_calls_release_the_gil():
    volume = big_sphere(128)
    done = threading.Event()

    def work():
        for _ in range(3):
            vdbscan.mesh_volume(volume, threads=1, sharp_features=True)
        done.set()

    ticks = 0
    worker = threading.Thread(target=work)
    start = time.perf_counter()
    worker.start()
    while not done.is_set():
        time.sleep(0.002)
        ticks += 1
    worker.join()
    elapsed = time.perf_counter() - start
    # With the GIL held for the whole call the main thread would wake only at the start and
    # end of each call; released, it wakes about every 2 ms (at least a quarter of that here).
    assert elapsed > 0.2, "the work is long enough to tell"
    assert ticks > elapsed / 0.002 / 4


def test_the_range_pipeline_reports_progress_and_cancels(tmp_path):
    scans = tmp_path / "scans"
    vdbscan.simulate_range("city", str(scans), views=3, width=96, height=72, focal_px=90.0)
    stages = []
    fused = vdbscan.fuse(str(scans), resolution=32, progress=lambda stage, f: stages.append(stage))
    assert stages and all(isinstance(s, str) for s in stages)
    with pytest.raises(vdbscan.Cancelled):
        vdbscan.fuse(str(scans), resolution=32, threads=1, progress=lambda stage, f: False)
    seen = []
    vdbscan.plan(fused.workspace, progress=lambda stage, f: seen.append(f))
    assert seen and all(0.0 <= f <= 1.0 for f in seen)
    with pytest.raises(vdbscan.Cancelled):
        vdbscan.plan(fused.workspace, threads=1, progress=lambda stage, f: False)
