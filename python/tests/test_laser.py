"""Laser-camera calibration from Python: the simulated board in clutter against its exact
transform, the same transform as `vdbscan calib-laser`, the degenerate paths, and TAPAS."""
import filecmp
import json
import os
import warnings

import numpy as np
import pytest

import vdbscan
from conftest import data_path, run_cli


def rotation_error_deg(a, b):
    c = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


def cli_transform(path):
    """cam_from_laser of a `vdbscan calib-laser` transform file, as a 4 x 4 matrix."""
    doc = json.loads(path.read_text())["cam_from_laser"]
    t = np.eye(4)
    t[:3, :3] = doc["rotation"]
    t[:3, 3] = doc["translation"]
    return t


@pytest.fixture(scope="module")
def boards(tmp_path_factory):
    """10 poses of the 7x5 board in clutter, 3 mm range noise (the CLI test's set)."""
    return vdbscan.simulate_laser_board(str(tmp_path_factory.mktemp("laser") / "data"), poses=10)


def test_simulate_laser_board_writes_what_the_command_line_writes(boards, tmp_path):
    run_cli("simulate", "laser-board", "--board-poses", 10, "--out", tmp_path / "cli")
    ours = os.path.dirname(boards["intrinsics"])
    names = sorted(os.listdir(ours))
    assert names == sorted(os.listdir(tmp_path / "cli")) and len(boards["scans"]) == 10
    match, mismatch, errors = filecmp.cmpfiles(ours, tmp_path / "cli", names, shallow=False)
    assert mismatch == [] and errors == []
    truth = np.array(json.loads((tmp_path / "cli" / "truth.json").read_text())["cam_from_laser"]).reshape(4, 4)
    assert np.array_equal(truth, boards["cam_from_laser"])


def test_calib_laser_recovers_the_simulated_transform_as_the_command_line(boards, tmp_path):
    summary = {}
    r = vdbscan.calib_laser(boards["scans"], boards["images"], boards["intrinsics"], board="7x5", square=30.0,
                            summary=summary)
    truth = boards["cam_from_laser"]
    # The CLI test's tolerances for 10 poses at 3 mm noise: 0.1 degree and 2 mm.
    assert rotation_error_deg(truth, r["cam_from_laser"]) < 0.1
    assert np.linalg.norm(truth[:3, 3] - r["cam_from_laser"][:3, 3]) < 2.0
    assert r["used_views"] == 10 and not r["degenerate"] and r["termination"] == "converged"
    assert r["covariance"].shape == (6, 6) and np.all(np.linalg.eigvalsh(r["covariance"]) > 0)
    assert summary["status"] == "ok" and summary["assigned_views"] == 10
    # The command line on the same files: the same transform, to the last bit.
    out = tmp_path / "T.json"
    run_cli("calib-laser", "--scans", *boards["scans"], "--images", *boards["images"], "--intrinsics",
            boards["intrinsics"], "--board", "7x5", "--square", 30, "--out", out)
    assert np.array_equal(cli_transform(out), r["cam_from_laser"])
    assert json.loads(out.read_text())["rms"] == r["rms"]


def test_parallel_boards_warn_with_a_guess_and_fail_when_strict(tmp_path):
    # Parallel boards leave the translation along them undetermined by the laser: without a
    # guess no consistent plane assignment exists (the first scan is named); with one the
    # estimate comes with a RuntimeWarning, and strict=True refuses it.
    # (Seed 2: with seed 1 the boards of `simulate laser-board --parallel-boards` are not
    # found even from the exact transform, by the command line either.)
    sim = vdbscan.simulate_laser_board(str(tmp_path / "par"), poses=8, parallel=True, seed=2)
    args = (sim["scans"], sim["images"], sim["intrinsics"])
    with pytest.raises(vdbscan.InputError, match="scan_00.xyz"):
        vdbscan.calib_laser(*args, board="7x5", square=30.0)
    guess = sim["cam_from_laser"].copy()
    guess[:3, 3] += [10.0, -10.0, 10.0]
    with pytest.warns(RuntimeWarning, match="near-degenerate"):
        r = vdbscan.calib_laser(*args, board="7x5", square=30.0, guess=guess)
    assert r["degenerate"] and r["degeneracy"]
    assert r["status"] == ("failed" if r["fraction_inside"] < 0.5 else "check")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(vdbscan.InputError, match="degenerate"):
            vdbscan.calib_laser(*args, board="7x5", square=30.0, guess=guess, strict=True)


def test_a_transform_that_misses_the_board_is_failed(tmp_path):
    # As `vdbscan calib-laser` (exit 1 there): the default parallel-board set from the exact
    # transform drifts until fewer than half of the board's laser points project onto the board.
    sim = vdbscan.simulate_laser_board(str(tmp_path / "miss"), parallel=True)
    with pytest.warns(RuntimeWarning, match="failed: only"):
        r = vdbscan.calib_laser(sim["scans"], sim["images"], sim["intrinsics"], board="7x5", square=30.0,
                                guess=sim["cam_from_laser"])
    assert r["status"] == "failed" and r["fraction_inside"] < 0.5


def test_calib_laser_bad_input(boards, tmp_path):
    with pytest.raises(vdbscan.InputError, match="2 scans but 1 images"):
        vdbscan.calib_laser(boards["scans"][:2], boards["images"][:1], boards["intrinsics"], board="7x5",
                            square=30.0)
    with pytest.raises(OSError, match="nothing.yml"):
        vdbscan.calib_laser(boards["scans"], boards["images"], str(tmp_path / "nothing.yml"), board="7x5",
                            square=30.0)
    with pytest.raises(vdbscan.InputError, match="loss"):
        vdbscan.calib_laser(boards["scans"], boards["images"], boards["intrinsics"], board="7x5", square=30.0,
                            loss="tukey")
    with pytest.raises(vdbscan.InputError, match=r"guess: shape must be \(4, 4\)"):
        vdbscan.calib_laser(boards["scans"], boards["images"], boards["intrinsics"], board="7x5", square=30.0,
                            guess=np.eye(3))


def test_tapas_equals_the_command_line(tmp_path):
    d = data_path("tapas-laser-camera")
    scans = [os.path.join(d, f"{k:03d}_hokuyo.log") for k in range(14)]
    images = [os.path.join(d, f"Image-{6 + k:02d}.png") for k in range(14)]
    intrinsics = os.path.join(d, "camera_intrinsics.txt")
    summary = {}
    r = vdbscan.calib_laser(scans, images, intrinsics, board="8x5", square=100.0, summary=summary)
    # The library's and the CLI test's figures: 13 of 14 views (Image-15 shows no board), RMS
    # below 10 mm, more than 75 % of the board points inside the board in the images.
    assert r["used_views"] == 13 and r["rms"] < 10.0 and r["fraction_inside"] > 0.75
    out = tmp_path / "T.json"
    run_cli("calib-laser", "--scans", *scans, "--images", *images, "--intrinsics", intrinsics, "--board", "8x5",
            "--square", 100, "--out", out)
    assert np.array_equal(cli_transform(out), r["cam_from_laser"])
