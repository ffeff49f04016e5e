"""`vdbscan view` from the command line: the page is written, bad input exits 2 naming the file."""
import json
import subprocess

import numpy as np

import vdbscan
from conftest import cli_path, run_cli


def test_view_writes_one_self_contained_page(tmp_path):
    n = 20
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    mesh = vdbscan.mesh_volume(np.sqrt((i - 9.5) ** 2 + (j - 9.5) ** 2 + (k - 9.5) ** 2) - 6.0, triangles=True)
    vdbscan.write_mesh(mesh, str(tmp_path / "ball.ply"))
    run_cli("view", tmp_path / "ball.ply", "--out", tmp_path / "view.html", "--json", tmp_path / "r.json")
    html = (tmp_path / "view.html").read_text()
    assert "<script src" not in html and "var DATA = " in html
    summary = json.loads((tmp_path / "r.json").read_text())["summary"]
    assert summary["triangles"] == len(mesh.faces) and summary["decimated"] is False
    assert summary["input_kind"] == "mesh"


def test_view_of_a_missing_result_exits_2_and_writes_nothing(tmp_path):
    out = tmp_path / "view.html"
    result = subprocess.run([cli_path(), "view", str(tmp_path / "nothing.ply"), "--out", str(out)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert "nothing.ply" in result.stderr
    assert not out.exists()
