"""CT: read a raw volume, threshold, isosurface; the same figures as `vdbscan ct`."""
import json

import numpy as np
import pytest

import vdbscan
from conftest import data_path, run_cli


def ball_phantom(tmp_path, n=48, radius=15.0, spacing=(0.5, 0.5, 1.0)):
    """A ball of density 1000 in air of 20, spacing in mm, stored as int16 little-endian raw."""
    s = np.array(spacing)
    c = (n - 1) / 2 * s
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    r = np.sqrt((i * s[0] - c[0]) ** 2 + (j * s[1] - c[1]) ** 2 + (k * s[2] - c[2]) ** 2)
    volume = np.where(r < radius * s[0], 1000, 20).astype("<i2")
    path = tmp_path / "ball.raw"
    volume.transpose(2, 1, 0).tofile(path)  # x fastest: slice k, row j, column i
    return str(path), volume, spacing


def test_read_volume_keeps_samples_and_spacing(tmp_path):
    path, volume, spacing = ball_phantom(tmp_path)
    summary = {}
    grid = vdbscan.read_volume(path, raw_dims=volume.shape, raw_type="int16le", spacing=spacing, summary=summary)
    assert summary["dims"] == list(volume.shape)
    assert grid.voxel_size == spacing
    dense = grid.to_numpy(bbox=((0, 0, 0), tuple(d - 1 for d in volume.shape)))
    assert np.array_equal(dense, volume.astype(np.float32))


def test_threshold_and_surface_equal_the_command_line(tmp_path):
    path, volume, spacing = ball_phantom(tmp_path)
    grid = vdbscan.read_volume(path, raw_dims=volume.shape, raw_type="int16le", spacing=spacing)
    t = vdbscan.threshold(grid, method="otsu")
    # Two-valued histogram: Otsu puts the threshold between the two values.
    assert 20 < t["threshold"] <= 1000 and t["method"] == "otsu"
    summary = {}
    mesh = vdbscan.ct_surface(grid, threshold="otsu", summary=summary)

    out = tmp_path / "cli.ply"
    report = tmp_path / "cli.json"
    dims = ",".join(map(str, volume.shape))
    run_cli("ct", path, "--raw-dims", dims, "--raw-type", "int16le", "--spacing", ",".join(map(str, spacing)),
            "--threshold", "otsu", "--out", out, "--json", report)
    cli = vdbscan.read_mesh(str(out))
    assert np.array_equal(cli.quads, mesh.quads)
    assert np.array_equal(cli.faces, mesh.faces)
    assert np.array_equal(cli.vertices, mesh.vertices.astype(np.float32).astype(np.float64))
    cli_summary = json.loads(report.read_text())["summary"]
    assert summary["threshold"] == t["threshold"] and summary["threshold_method"] == "otsu"
    assert json.dumps(summary["thresholds"], sort_keys=True) == json.dumps(cli_summary["thresholds"], sort_keys=True)


def test_cthead_bone_from_numpy_spans_the_skull():
    folder = data_path("ct/CThead")
    grid = vdbscan.read_volume(folder + "/CThead.1", raw_dims=(256, 256, 113), raw_type="int16be",
                               spacing=(1.0, 1.0, 2.0))
    volume = grid.to_numpy(bbox=((0, 0, 0), (255, 255, 112)))
    assert volume.shape == (256, 256, 113) and volume.min() >= 0 and volume.max() <= 3272
    # Bone: above 1400 (soft tissue is about 1080, README), meshed from NumPy.
    mesh = vdbscan.mesh_volume(volume, iso=1400.0, inside_above=True, spacing=(1.0, 1.0, 2.0), triangles=True)
    lo, hi = mesh.bounds()
    # The skull spans most of the field of view (samples 0..255 x 0..255 x 0..224 mm); where it
    # reaches the first or last slice the surface closes against the background at most one
    # voxel beyond, so the extent stays below (n + 1) voxels.
    assert np.all(hi - lo > np.array([120.0, 150.0, 150.0]))
    assert np.all(hi - lo < np.array([257.0, 257.0, 228.0]))


def test_filter_chain_removes_an_outlier_and_equals_the_command_line(tmp_path):
    path, volume, spacing = ball_phantom(tmp_path)
    spiked = volume.copy()
    spiked[3, 4, 5] = 3000  # one isolated outlier in the air: a 3 x 3 median removes it exactly
    spiked.transpose(2, 1, 0).tofile(path)
    dims = ",".join(map(str, volume.shape))
    grid = vdbscan.read_volume(path, raw_dims=volume.shape, raw_type="int16le", spacing=spacing)
    median = vdbscan.filter_ct(grid, median=1)
    dense = median.to_numpy(bbox=((0, 0, 0), tuple(d - 1 for d in volume.shape)))
    assert dense[3, 4, 5] == 20
    assert grid.to_numpy(bbox=((3, 4, 5), (3, 4, 5)))[0, 0, 0] == 3000  # the input is not changed
    # The whole chain as `vdbscan ct --median 1 --gaussian 0.7` runs it: the same mesh.
    mesh = vdbscan.ct_surface(vdbscan.filter_ct(grid, median=1, gaussian=0.7), threshold="otsu")
    out = tmp_path / "cli.ply"
    run_cli("ct", path, "--raw-dims", dims, "--raw-type", "int16le", "--spacing", ",".join(map(str, spacing)),
            "--median", "1", "--gaussian", "0.7", "--threshold", "otsu", "--out", out)
    cli = vdbscan.read_mesh(str(out))
    assert len(mesh.quads) > 0 and np.array_equal(cli.quads, mesh.quads)
    assert np.array_equal(cli.vertices, mesh.vertices.astype(np.float32).astype(np.float64))


def test_filter_ct_bad_options_name_the_field(tmp_path):
    path, volume, spacing = ball_phantom(tmp_path)
    grid = vdbscan.read_volume(path, raw_dims=volume.shape, raw_type="int16le", spacing=spacing)
    with pytest.raises(ValueError, match="radius"):
        vdbscan.filter_ct(grid, median=99)
    with pytest.raises(ValueError, match="kappa"):
        vdbscan.filter_ct(grid, diffusion=3, kappa=-1)
