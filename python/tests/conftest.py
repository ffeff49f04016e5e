"""Shared fixtures of the Python tests: the module, the command line, the real data.

Real data follows the rule of the C++ tests (tests/support): with VDBSCAN_DATA unset a test
that needs it is skipped with a message; with VDBSCAN_DATA set a missing file fails it.
"""
import os
import subprocess

import pytest

import vdbscan  # noqa: F401  (fails the whole suite when the module is not importable)


def data_path(relative):
    root = os.environ.get("VDBSCAN_DATA")
    if not root:
        pytest.skip("VDBSCAN_DATA is not set: real-data test skipped")
    path = os.path.join(root, relative)
    if not os.path.exists(path):
        pytest.fail(f"VDBSCAN_DATA is set but {path} is missing")
    return path


def cli_path():
    path = os.environ.get("VDBSCAN_CLI")
    if not path:
        build = os.environ.get("VDBSCAN_BUILD_DIR", "")
        path = os.path.join(build, "vdbscan") if build else ""
    if not path or not os.path.exists(path):
        pytest.fail("the vdbscan command is not found (set VDBSCAN_CLI; ctest sets it)")
    return path


def run_cli(*args):
    result = subprocess.run([cli_path(), *map(str, args), "--quiet"], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f"vdbscan {' '.join(map(str, args))} failed: {result.stderr}"
    return result


@pytest.fixture(scope="session")
def sphere_dataset(tmp_path_factory):
    """A small simulated turntable data set of the built-in sphere (12 views, 160 x 120)."""
    folder = tmp_path_factory.mktemp("sphere") / "data"
    vdbscan.simulate_turntable("sphere", str(folder), views=12, width=160, height=120, focal_px=200.0,
                               elevation_deg=30.0)
    return folder
