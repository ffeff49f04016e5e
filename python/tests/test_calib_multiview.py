"""Calibration and triangulation from Python: the same numbers as `vdbscan calibrate` and
`vdbscan triangulate`, checked against OpenCV's sample set and a simulated rig's truth."""
import glob
import json
import os

import numpy as np
import pytest

import vdbscan
from conftest import data_path, run_cli


def opencv_left_images():
    folder = data_path("opencv-chessboard")
    images = sorted(glob.glob(os.path.join(folder, "left*.jpg")))
    assert len(images) == 13
    return images


def test_calibrate_reproduces_the_documented_opencv_result(tmp_path):
    # docs/calibration.md: RMS 0.409 px, fx 536.07, fy 536.02, left02 flagged (Debian 12's
    # OpenCV 4.6; margins: the rounding of the printed values).
    summary = {}
    out = tmp_path / "cameras.json"
    r = vdbscan.calibrate(opencv_left_images(), board="9x6", square=25.0, out=str(out), summary=summary)
    assert abs(r["rms_px"] - 0.409) < 0.0015
    K = r["camera"]["K"]
    assert K.shape == (3, 3)
    assert abs(K[0, 0] - 536.07) < 0.01 and abs(K[1, 1] - 536.02) < 0.01
    assert r["outlier_views"] == ["left02"]
    assert len(r["cameras"]) == 13 and r["cameras"][0]["cam_from_world"].shape == (4, 4)
    assert summary["used_views"] == 13
    # The file written is the command line's: the same camera set as `vdbscan calibrate`.
    cli = tmp_path / "cli.json"
    run_cli("calibrate", *opencv_left_images(), "--board", "9x6", "--square", "25", "--out", cli)
    ours, theirs = json.loads(out.read_text()), json.loads(cli.read_text())
    assert ours["cameras"] == theirs["cameras"]


def test_calibrate_errors_are_value_errors():
    with pytest.raises(ValueError, match="board"):
        vdbscan.calibrate(["a.png", "b.png", "c.png"], board="9x9", square=25.0)
    with pytest.raises(ValueError, match="detector"):
        vdbscan.calibrate(["a.png"], board="9x6", square=25.0, detector="fast")


def test_triangulate_matches_truth_and_the_command_line(tmp_path):
    rig = tmp_path / "rig"
    run_cli("triangulate", "--simulate-mirror-rig", rig)
    summary = {}
    r = vdbscan.triangulate(str(rig), summary=summary)
    truth = np.array(json.loads((rig / "truth.json").read_text())["points_in_world"])
    points = r["points"]
    assert points.shape == (20, 3) and r["sigma"].shape == (20, 3)
    # Nearest true centre of each point: docs/triangulation.md's worked example, max 0.0117 mm.
    err = np.min(np.linalg.norm(points[:, None, :] - truth[None, :, :], axis=2), axis=1)
    assert err.max() < 0.012
    assert r["pair"] in ((1, 3), (0, 2)) and r["pair_points"].shape == (20, 3)
    assert summary["matching"]["pair_matches"] == 120
    # The command line's points, in its double-precision JSON report.
    report = tmp_path / "report.json"
    run_cli("triangulate", rig, "--out", tmp_path / "marks.ply", "--json", report)
    cli = np.array([p["all_views"]["point_in_world"] for p in json.loads(report.read_text())["summary"]["points"]])
    assert np.array_equal(cli, points)


def test_triangulate_missing_folder_is_an_os_or_value_error(tmp_path):
    with pytest.raises((ValueError, OSError), match="nowhere"):
        vdbscan.triangulate(str(tmp_path / "nowhere"))
