"""Whole processes, as a user runs them: the CLI's start-up and one render, mesh preparation of a
1.3M-face mesh, and the peak memory of a 4K frame of it.

- **warm render**: `polyshade render bunny.ply --size 1920x1080 -o out.png` (the Stanford bunny
  of ../shared/meshes, 69,451 faces, ascii PLY) with the kernel cache filled by an untimed first
  run; wall time of the whole process, several runs.
- **help**: `polyshade --help`, wall time.
- **mesh preparation**: a fresh process reads an icosphere of subdivision 8 (1,310,720 faces,
  written here as binary PLY and as OBJ) with `load_mesh` and builds its shading normals
  (`Mesh.shading()`, what every render needs first); timed inside the process from before
  `import polyshade` (imports included) to the finished ShadingMesh.
- **peak memory**: maximum resident set size (`wait4`'s ru_maxrss) of `polyshade render ico8.ply
  --size 3840x2160 --mode phong -o out.png`: mesh, normals, frame buffers and the PNG.

The console script next to the running Python is used when there is one (what `pip install .`
makes), else `python -m polyshade`, with the polyshade being measured first on PYTHONPATH and
.pyc files allowed (benchmarks/common.py, child_env).
"""
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import common
from .common import markdown_table

BUNNY = common.REPO_ROOT.parent / "shared" / "meshes" / "bunny.ply"

PREP_CHILD = r"""
import sys, time
t0 = time.perf_counter()
from polyshade.mesh import load_mesh
mesh = load_mesh(sys.argv[1])
t1 = time.perf_counter()
mesh.shading("mean", None, orient_outward=True)
t2 = time.perf_counter()
print(f"TIMES {t1 - t0} {t2 - t1}")
"""


def _command():
    script = Path(sys.executable).parent / "polyshade"
    return [str(script)] if script.exists() else [sys.executable, "-m", "polyshade"]


def _run(argv):
    """(wall seconds, max RSS in MB, stdout) of one process; RuntimeError when it fails."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=common.child_env())
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    out, err = proc.stdout.read().decode(), proc.stderr.read().decode()
    proc.stdout.close()
    proc.stderr.close()
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {proc.returncode}: {err[-2000:]}")
    return wall, usage.ru_maxrss / 1024.0, out


def _write_ply(path, vertices, triangles):
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(vertices)}\n"
              "property float x\nproperty float y\nproperty float z\n"
              f"element face {len(triangles)}\nproperty list uchar int vertex_indices\nend_header\n")
    faces = np.empty(len(triangles), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"] = 3
    faces["i"] = triangles
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(np.ascontiguousarray(vertices, dtype="<f4").tobytes())
        f.write(faces.tobytes())


def _write_obj(path, vertices, triangles):
    with open(path, "w") as f:
        np.savetxt(f, vertices, fmt="v %.9g %.9g %.9g")
        np.savetxt(f, triangles + 1, fmt="f %d %d %d")


def _summary(values):
    values = sorted(values)
    return {"median": common.median(values), "min": values[0], "max": values[-1], "runs": len(values)}


def run(repeats=7):
    from polyshade.primitives import icosphere

    command = _command()
    result = {"command": " ".join(Path(c).name if i == 0 else c for i, c in enumerate(command))}
    with tempfile.TemporaryDirectory(prefix="polyshade-process-") as tmp:
        tmp = Path(tmp)
        if BUNNY.exists():
            argv = command + ["render", str(BUNNY), "--size", "1920x1080", "-o", str(tmp / "bunny.png")]
            _run(argv)  # fills the kernel cache if it is empty; not timed
            runs = [_run(argv) for _ in range(repeats)]
            result["warm_render"] = _summary([w for w, _, _ in runs])
            result["warm_render"]["max_rss_mb"] = max(m for _, m, _ in runs)
        else:
            result["warm_render"] = None
            common.log(f"  process: {BUNNY} not found, warm render skipped")
        result["help"] = _summary([_run(command + ["--help"])[0] for _ in range(repeats)])

        vertices, triangles = icosphere(8)
        _write_ply(tmp / "ico8.ply", vertices, triangles)
        _write_obj(tmp / "ico8.obj", vertices, triangles)
        result["prep_faces"] = int(len(triangles))
        for kind in ("ply", "obj"):
            loads, normals, totals = [], [], []
            for _ in range(3):
                _, _, out = _run([sys.executable, "-c", PREP_CHILD, str(tmp / f"ico8.{kind}")])
                load_s, shade_s = (float(x) for x in out.split("TIMES", 1)[1].split())
                loads.append(load_s)
                normals.append(shade_s)
                totals.append(load_s + shade_s)
            result[f"prep_{kind}"] = {"load": _summary(loads), "normals": _summary(normals), "total": _summary(totals)}

        memory = []
        for mode in ("phong", "gouraud"):
            _, rss, _ = _run(command + ["render", str(tmp / "ico8.ply"), "--size", "3840x2160", "--mode", mode,
                                        "-o", str(tmp / "ico8.png")])
            memory.append({"mode": mode, "max_rss_mb": rss})
        result["memory"] = memory
    common.log("  process: warm render {}, prep ply {:.2f} s".format(
        f"{result['warm_render']['median']:.2f} s" if result["warm_render"] else "skipped",
        result["prep_ply"]["total"]["median"]))
    return result


def _s(stat):
    return f"{stat['median']:.2f} ({stat['min']:.2f}-{stat['max']:.2f})"


def table(result):
    cmd = result["command"]
    rows = []
    w = result["warm_render"]
    if w:
        rows.append([f"`{cmd} render bunny.ply --size 1920x1080 -o out.png`, warm cache", _s(w),
                     f"max RSS {w['max_rss_mb']:.0f} MB", "0.6 s"])
    rows.append([f"`{cmd} --help`", _s(result["help"]), "", "0.3 s"])
    for kind in ("ply", "obj"):
        p = result[f"prep_{kind}"]
        rows.append([f"load + normals, {result['prep_faces']:,} faces, {kind.upper()} (fresh process)", _s(p["total"]),
                     f"load {_s(p['load'])}, normals {_s(p['normals'])}", "2 s"])
    for m in result["memory"]:
        rows.append([f"peak memory, `render ico8.ply --size 3840x2160 --mode {m['mode']}`", f"{m['max_rss_mb']:.0f} MB",
                     "", "1 GB"])
    return markdown_table(["what", "seconds: median (min-max)", "detail", "issue 8 target"], rows)
