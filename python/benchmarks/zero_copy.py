"""Time and memory of the NumPy boundary (docs/python.md, "Zero-copy"): reading the arrays of a
1M-vertex mesh, and a 256^3 float32 volume going into Grid.from_numpy and mesh_volume.

Run: PYTHONPATH=build/python /usr/bin/python3 python/benchmarks/zero_copy.py
Each case runs in a fresh interpreter; memory is the peak resident set size during the first
call above the resident size before it (VmHWM, reset through /proc/self/clear_refs), time the
best of 3 calls after it.
"""
import subprocess
import sys

CASES = {
    "mesh arrays (1M vertices, 2M triangles)": """
n = 1_000_000
mesh = vdbscan.Mesh(np.random.default_rng(1).random((n, 3)),
                    faces=np.random.default_rng(2).integers(0, n, (2 * n, 3), dtype=np.int32))
def call():
    v, f = mesh.vertices, mesh.faces
    return float(v[0, 0]) + int(f[0, 0])
""",
    "Grid.from_numpy (256^3 float32, C order)": """
volume = np.random.default_rng(1).random((256, 256, 256), dtype=np.float32)
def call():
    return vdbscan.Grid.from_numpy(volume).active_voxel_count
""",
    "mesh_volume (256^3 float32, Fortran order)": """
n = 256
i, j, k = np.meshgrid(*(np.arange(n, dtype=np.float32),) * 3, indexing="ij")
volume = np.asfortranarray(np.sqrt((i - 127.5) ** 2 + (j - 127.5) ** 2 + (k - 127.5) ** 2) - 100.0)
del i, j, k
def call():
    return vdbscan.mesh_volume(volume, threads=1, normals=False).face_count()
""",
}

RUN = """
import time
import numpy as np
import vdbscan
{setup}
def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1])
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # resets VmHWM to the current resident size
before = status("VmRSS:")
call()
after = status("VmHWM:")
best = 1e9
for _ in range(3):
    t = time.perf_counter()
    call()
    best = min(best, time.perf_counter() - t)
print(f"{{best * 1e3:.1f}} ms, peak RSS +{{(after - before) / 1024:.0f}} MB")
"""

for name, setup in CASES.items():
    out = subprocess.run([sys.executable, "-c", RUN.format(setup=setup)], capture_output=True, text=True)
    print(f"{name}: {out.stdout.strip() or out.stderr.strip()}")
