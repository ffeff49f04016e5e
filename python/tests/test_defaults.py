"""Options as keyword arguments with the C++ defaults: every keyword of a binding that has a
flag of its command has the default that command's --help shows (the library's, bound by CLI11)."""
import re
import subprocess

import pytest

import vdbscan
from conftest import cli_path

# Python function -> command, and the keywords whose flag is named otherwise.
BINDINGS = {
    "fuse": ("fuse", {}),
    "plan": ("plan", {"breakdown_deg": "breakdown", "fov_deg": "fov", "cluster_voxels": "cluster"}),
    "calib_laser": ("calib-laser", {}),
    "ct_surface": ("ct", {}),
    "filter_ct": ("ct", {}),
    "reconstruct": ("reconstruct", {}),
    "visual_hull": ("hull", {}),
    "calibrate": ("calibrate", {"subpix_window": "subpix-window"}),
    "triangulate": ("triangulate", {}),
    "segment": ("segment", {"edge_close": "edge-close", "difference": "difference"}),
    "mesh_grid": ("mesh", {}),
}


def python_defaults(function):
    """Keyword -> default text from the binding's signature line (pybind11's docstring)."""
    signature = function.__doc__.splitlines()[0]
    return {name: value.strip("'") for name, value in re.findall(r"(\w+): [^=,]+ = ([^,)]+)", signature)}


def cli_defaults(command):
    """Flag -> default of `vdbscan COMMAND --help` ("--flag TYPE=DEFAULT")."""
    text = subprocess.run([cli_path(), *command.split(), "--help"], capture_output=True, text=True, timeout=60).stdout
    return dict(re.findall(r"--([a-z0-9-]+) [A-Z]+(?::[^\n]*?)?=([^=\s]+)(?=\s)", text))


def same(a, b):
    try:
        return float(a) == float(b)
    except ValueError:
        return a.lower() == b.lower()


@pytest.mark.parametrize("name", sorted(BINDINGS))
def test_keyword_defaults_are_the_commands(name):
    command, renamed = BINDINGS[name]
    ours = python_defaults(getattr(vdbscan, name))
    theirs = cli_defaults(command)
    compared = 0
    for keyword, value in ours.items():
        flag = renamed.get(keyword, keyword.replace("_", "-"))
        if flag in theirs and value not in ("None",):
            assert same(value, theirs[flag]), f"{name}({keyword}={value}) but vdbscan {command} --{flag}={theirs[flag]}"
            compared += 1
    assert compared >= 1, f"no keyword of {name} matched a flag of vdbscan {command}: {sorted(theirs)}"
