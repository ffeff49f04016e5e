#!/usr/bin/python3
"""End-to-end peers of `vdbscan ct`: load + threshold + mesh, each tool in its own process.

Volumes: CThead (113 slices of 256 x 256 int16 big-endian, $VDBSCAN_DATA/ct/CThead, background
900 = air dropped) and the 512^3 float32 phantom sphere that bench_ct writes to
$TMPDIR/vdbscan_bench_ct/sphere512.raw (background -500). Each tool reads the same raw files,
takes Otsu's threshold over the samples above the background, and meshes at it:

- vdbscan ct (dual and classic marching cubes), 1 and 2 threads: times from its --json report
  (read, histogram + thresholds, mesh; the topology check and the mesh file write excluded),
  peak memory from /usr/bin/time.
- VTK vtkFlyingEdges3D (python3-vtk9), 1 and 2 threads (vtkSMPTools), numpy reading the raw
  data, skimage.filters.threshold_otsu on the samples above the background.
- scikit-image measure.marching_cubes (lewiner, one thread), same loading and threshold.

Streaming (docs/scaling.md): the int16 512^3 stream phantom bench_ct writes to
$TMPDIR/vdbscan_bench_ct/stream512.raw meshed by `vdbscan ct` in memory and with --slab 64 (and
--slab 32), each in its own process: wall time, peak memory and their ratios to in memory.

MPI (docs/scaling.md, "Many machines"): the same stream phantom with --slab 64 as one process and
under `mpirun -np 1` and `-np 2` (1 thread per rank), when mpirun is installed: wall and CPU time
(user + system of mpirun and every rank, /usr/bin/time), the largest process's peak memory, each
rank's meshing time and bytes read, and whether the file equals the single-process one. Alone:
    /usr/bin/python3 benchmarks/ct_peers.py mpi

Peak memory is the process's maximum resident set; the Python peers' interpreter and imports
(their baseline, also printed) are part of it. Run with Debian's python:
    VDBSCAN_DATA=/work/shared/data /usr/bin/python3 benchmarks/ct_peers.py
"""
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def volumes():
    data = os.environ.get("VDBSCAN_DATA", os.path.join(ROOT, "..", "shared", "data"))
    out = []
    head = os.path.join(data, "ct", "CThead")
    if os.path.isdir(head):
        out.append({"name": "CThead 256x256x113", "path": head, "kind": "cthead", "dims": (256, 256, 113),
                    "spacing": (1.0, 1.0, 2.0), "background": 900.0,
                    "cli": ["--raw-dims", "256,256,113", "--raw-type", "int16be", "--spacing", "1,1,2"]})
    tmp = os.path.join(os.environ.get("TMPDIR", "/tmp"), "vdbscan_bench_ct")
    txt = os.path.join(tmp, "sphere512.txt")
    if os.path.exists(txt):
        x, y, z, h = open(txt).read().split()
        dims = (int(x), int(y), int(z))
        out.append({"name": "phantom sphere %dx%dx%d" % dims, "path": os.path.join(tmp, "sphere512.raw"),
                    "kind": "raw", "dims": dims, "spacing": (float(h),) * 3, "background": -500.0,
                    "cli": ["--raw-dims", "%d,%d,%d" % dims, "--raw-type", "float32", "--spacing", "%s,%s,%s" % (h, h, h)]})
    return out


def load(v):
    import numpy as np
    nx, ny, nz = v["dims"]
    if v["kind"] == "cthead":
        sl = [np.fromfile(os.path.join(v["path"], "CThead.%d" % (k + 1)), dtype=">i2").reshape(ny, nx) for k in range(nz)]
        return np.stack(sl).astype(np.float32)
    return np.fromfile(v["path"], dtype="<f4").reshape(nz, ny, nx)


def peer(tool, v, threads):
    """Child process: prints one JSON line with the timings and peak memory."""
    import numpy as np
    from skimage import filters
    if tool == "vtk":
        import vtk
        from vtk.util import numpy_support
        vtk.vtkSMPTools.Initialize(threads)
    else:
        from skimage import measure
    filters.threshold_otsu(np.arange(16.0))  # skimage imports its submodules on first use
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    t0 = time.perf_counter()
    vol = load(v)
    t1 = time.perf_counter()
    iso = float(filters.threshold_otsu(vol[vol > v["background"]]))
    t2 = time.perf_counter()
    sx, sy, sz = v["spacing"]
    if tool == "vtk":
        img = vtk.vtkImageData()
        nz, ny, nx = vol.shape
        img.SetDimensions(nx, ny, nz)
        img.SetSpacing(sx, sy, sz)
        img.GetPointData().SetScalars(numpy_support.numpy_to_vtk(vol.ravel(order="C"), deep=False,
                                                                 array_type=vtk.VTK_FLOAT))
        fe = vtk.vtkFlyingEdges3D()
        fe.SetInputData(img)
        fe.SetValue(0, iso)
        fe.ComputeNormalsOff()
        fe.ComputeGradientsOff()
        fe.ComputeScalarsOff()
        fe.Update()
        tris = fe.GetOutput().GetNumberOfPolys()
    else:
        _, faces, _, _ = measure.marching_cubes(vol, iso, spacing=(sz, sy, sx))
        tris = len(faces)
    t3 = time.perf_counter()
    print(json.dumps({"load": t1 - t0, "threshold": t2 - t1, "mesh": t3 - t2, "iso": iso, "triangles": tris,
                      "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, "base_mb": base}))


def vdbscan_run(v, mesher, threads, work):
    exe = os.path.join(ROOT, "build", "vdbscan")
    rep = os.path.join(work, "r.json")
    cmd = ["/usr/bin/time", "-f", "MAXRSS %M", exe, "ct", v["path"]] + v["cli"] + [
        "--background", str(v["background"]), "--threshold", "otsu", "--mesher", mesher, "--triangles",
        "--no-normals", "--threads", str(threads), "--quiet", "--out", os.path.join(work, "m.ply"), "--json", rep]
    p = subprocess.run(cmd, capture_output=True, text=True, check=True)
    rss = [float(l.split()[1]) / 1024.0 for l in p.stderr.splitlines() if l.startswith("MAXRSS")][0]
    r = json.load(open(rep))
    t = r["timings_s"]
    tris = r["summary"]["mesh"].get("triangles", 0)
    # "mesh" is the mesher's own time: the topology check vdbscan adds is left out, as the
    # peers do none.
    return {"load": t["read"], "threshold": t["histogram"], "mesh": t["mesh"],
            "iso": r["summary"]["threshold"], "triangles": tris, "peak_mb": rss, "base_mb": float("nan")}


def streaming_table(work):
    """`vdbscan ct` in memory vs streamed on the stream phantom: time and peak memory."""
    tmp = os.path.join(os.environ.get("TMPDIR", "/tmp"), "vdbscan_bench_ct")
    raw = os.path.join(tmp, "stream512.raw")
    if not os.path.exists(os.path.join(tmp, "stream512.txt")):
        print("no stream phantom: run bench_ct first (it writes stream512.raw)", file=sys.stderr)
        return
    exe = os.path.join(ROOT, "build", "vdbscan")
    print()
    print("| volume | run | threads | total s | x in memory | peak MB | x in memory | slabs | bytes read |")
    print("|---|---|---|---|---|---|---|---|---|")
    for threads in (1, 2):
        ref = None
        for label, extra in (("in memory", []), ("--slab 64", ["--slab", "64"]), ("--slab 32", ["--slab", "32"])):
            rep = os.path.join(work, "s.json")
            cmd = ["/usr/bin/time", "-f", "MAXRSS %M", exe, "ct", raw, "--raw-dims", "512,512,512", "--raw-type",
                   "int16le", "--background", "150", "--threshold", "500", "--threads", str(threads), "--quiet",
                   "--out", os.path.join(work, "s.ply"), "--json", rep] + extra
            p = subprocess.run(cmd, capture_output=True, text=True, check=True)
            rss = [float(l.split()[1]) / 1024.0 for l in p.stderr.splitlines() if l.startswith("MAXRSS")][0]
            r = json.load(open(rep))
            total = r["timings_s"]["total"]
            stream = r["summary"].get("stream", {})
            if ref is None:
                ref = (total, rss)
            print("| stream phantom 512^3 int16 | %s | %d | %.2f | %.2f | %.0f | %.2f | %s | %s |" % (
                label, threads, total, total / ref[0], rss, rss / ref[1], stream.get("slabs", "-"),
                stream.get("bytes_read", "-")))
            sys.stdout.flush()


def mpi_table(work):
    """One process vs `mpirun -np 1` and `-np 2` on the stream phantom, slabs of 64."""
    tmp = os.path.join(os.environ.get("TMPDIR", "/tmp"), "vdbscan_bench_ct")
    raw = os.path.join(tmp, "stream512.raw")
    if not os.path.exists(os.path.join(tmp, "stream512.txt")):
        print("no stream phantom: run bench_ct first (it writes stream512.raw)", file=sys.stderr)
        return
    mpirun = "/usr/bin/mpirun"
    if not os.path.exists(mpirun):
        print("no %s: install openmpi-bin (and build vdbscan with libopenmpi-dev)" % mpirun, file=sys.stderr)
        return
    exe = os.path.join(ROOT, "build", "vdbscan")
    flags = [exe, "ct", raw, "--raw-dims", "512,512,512", "--raw-type", "int16le", "--background", "150",
             "--threshold", "500", "--slab", "64", "--threads", "1", "--quiet"]
    print()
    print("load average before: %s" % open("/proc/loadavg").read().split()[0])
    print("| run | wall s | x one process | CPU s | peak MB | each rank's slabs s | bytes read per rank | same file |")
    print("|---|---|---|---|---|---|---|---|")
    ref = None
    mpi = [mpirun, "--allow-run-as-root", "--oversubscribe", "-np"]
    for label, prefix in (("one process", []), ("mpirun -np 1", mpi + ["1"]), ("mpirun -np 2", mpi + ["2"])):
        rep, out = os.path.join(work, "p.json"), os.path.join(work, "p%d.ply" % len(prefix))
        cmd = ["/usr/bin/time", "-f", "TIME %e %U %S %M"] + prefix + flags + ["--out", out, "--json", rep]
        p = subprocess.run(cmd, capture_output=True, text=True, check=True)
        wall, user, system, rss = [float(x) for x in
                                   [l for l in p.stderr.splitlines() if l.startswith("TIME")][0].split()[1:]]
        st = json.load(open(rep))["summary"]["stream"]
        data = open(out, "rb").read()
        if ref is None:
            ref = (wall, data)
        print("| %s | %.2f | %.2f | %.2f | %.0f | %s | %s | %s |" % (
            label, wall, wall / ref[0], user + system, rss / 1024.0,
            " / ".join("%.2f" % x for x in st.get("rank_seconds_mesh", [])) or "-",
            " / ".join(str(x) for x in st.get("rank_bytes_read", [st["bytes_read"]])),
            "yes" if data == ref[1] else "NO"))
        sys.stdout.flush()
    print("load average after: %s" % open("/proc/loadavg").read().split()[0])


def main():
    if len(sys.argv) == 4 and sys.argv[1] in ("vtk", "skimage"):
        v = [x for x in volumes() if x["name"] == sys.argv[2]][0]
        peer(sys.argv[1], v, int(sys.argv[3]))
        return
    if len(sys.argv) == 2 and sys.argv[1] == "streaming":
        with tempfile.TemporaryDirectory() as work:
            streaming_table(work)
        return
    if len(sys.argv) == 2 and sys.argv[1] == "mpi":
        with tempfile.TemporaryDirectory() as work:
            mpi_table(work)
        return
    vs = volumes()
    if not vs:
        print("no volumes: set VDBSCAN_DATA and run bench_ct first (it writes the phantom)", file=sys.stderr)
        return
    print("| volume | tool | threads | load s | threshold s | mesh s | total s | x vdbscan dmc | peak MB (baseline) | triangles | iso |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as work:
        for v in vs:
            for threads in (1, 2):
                rows = []
                for mesher in ("dmc", "mc"):
                    rows.append(("vdbscan ct --mesher " + mesher, vdbscan_run(v, mesher, threads, work)))
                for tool, label in (("vtk", "VTK vtkFlyingEdges3D"), ("skimage", "scikit-image marching_cubes")):
                    if tool == "skimage" and threads == 2:
                        continue  # single-threaded
                    out = subprocess.run(["/usr/bin/python3", __file__, tool, v["name"], str(threads)],
                                         capture_output=True, text=True, check=True).stdout
                    rows.append((label, json.loads(out.strip().splitlines()[-1])))
                ref = rows[0][1]["load"] + rows[0][1]["threshold"] + rows[0][1]["mesh"]
                for label, r in rows:
                    total = r["load"] + r["threshold"] + r["mesh"]
                    base = "" if r["base_mb"] != r["base_mb"] else " (%.0f)" % r["base_mb"]
                    print("| %s | %s | %d | %.3f | %.3f | %.3f | %.3f | %.2f | %.0f%s | %d | %.1f |" % (
                        v["name"], label, threads, r["load"], r["threshold"], r["mesh"], total, total / ref,
                        r["peak_mb"], base, r["triangles"], r["iso"]))
                sys.stdout.flush()
        streaming_table(work)
        mpi_table(work)


if __name__ == "__main__":
    main()
