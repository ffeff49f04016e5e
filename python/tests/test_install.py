"""`cmake --install` of the build tree: the command goes to PREFIX/bin and the module into the
interpreter's site-packages, and both work from there (installed under DESTDIR, so the test
changes nothing outside its temporary folder)."""
import glob
import os
import shutil
import subprocess
import sys

import pytest


def test_cmake_install_gives_a_working_command_and_module(tmp_path):
    build = os.environ.get("VDBSCAN_BUILD_DIR")
    if not build:
        pytest.fail("VDBSCAN_BUILD_DIR is not set (ctest sets it)")
    cmake = shutil.which("cmake")
    if not cmake:
        pytest.fail("cmake is not on PATH")
    env = dict(os.environ, DESTDIR=str(tmp_path))
    subprocess.run([cmake, "--install", build], check=True, env=env, capture_output=True, timeout=300)
    modules = glob.glob(str(tmp_path / "**" / "vdbscan*.so"), recursive=True)
    commands = [p for p in glob.glob(str(tmp_path / "**" / "bin" / "vdbscan"), recursive=True)]
    assert len(modules) == 1, modules
    assert len(commands) == 1, commands
    # The module is installed for this interpreter: its site-packages path under DESTDIR.
    assert "site-packages" in modules[0] or "dist-packages" in modules[0]
    check = "import vdbscan, sys; m = vdbscan.make_scene('sphere'); print(vdbscan.__file__, len(m.vertices))"
    # cwd: `python -c` puts the working folder first on sys.path, and ctest runs in build/python,
    # which holds the build tree's module.
    out = subprocess.run([sys.executable, "-c", check], check=True, capture_output=True, text=True,
                         env=dict(os.environ, PYTHONPATH=os.path.dirname(modules[0])), timeout=120,
                         cwd=str(tmp_path))
    assert out.stdout.startswith(modules[0]) and int(out.stdout.split()[1]) > 100
    version = subprocess.run([commands[0], "--version"], check=True, capture_output=True, text=True, timeout=60)
    assert "vdbscan" in version.stdout
