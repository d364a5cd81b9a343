"""JIT compile time, measured apart from every frame time.

A fresh Python process with NUMBA_CACHE_DIR set to a new, empty temporary folder prepares a mesh
and renders each mode once (cold: compiles every kernel), then once more (warm); a second fresh
process with the same, now filled, cache does the same (loading from the cache). On an empty cache
the mesh preparation, the first step that needs a kernel, compiles every kernel a frame needs
(polyshade/precompile.py), part of them in a second Python process, so that the first frames only
load them. A third process on an empty cache of its own does the same with
POLYSHADE_COMPILE_JOBS=1: the whole compile in one process, for comparison. The three run COLD_RUNS
times, in turn; reported is the run whose cold process took the median wall time (the import time,
the mesh preparation, each mode's first frame and its second), and the range of all of them.
"""
import json
import subprocess
import sys
import tempfile
import time

from . import common
from .common import markdown_table

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from polyshade.mesh import Mesh
from polyshade.pipeline import render_frame
from polyshade.primitives import icosphere
from polyshade.scene import load_scene
t_import = time.perf_counter() - t0
mesh = Mesh.from_arrays(*icosphere(3))
t = time.perf_counter()
mesh.shading("mean", None, orient_outward=True)
out = {"import_s": t_import, "prepare_s": time.perf_counter() - t, "modes": {}}
for mode in ("none", "flat", "gouraud", "phong"):
    scene = load_scene({"mode": mode, "width": 256, "height": 256, "camera": {"eye": [0, 0, 3]}})
    t = time.perf_counter(); render_frame(mesh, scene, threads=%(threads)d); first = time.perf_counter() - t
    t = time.perf_counter(); render_frame(mesh, scene, threads=%(threads)d); second = time.perf_counter() - t
    out["modes"][mode] = {"first_s": first, "second_s": second}
out["total_s"] = time.perf_counter() - t0
print("JSON" + json.dumps(out))
"""


def _child(cache_dir, threads, compile_jobs=None):
    env = common.child_env(NUMBA_CACHE_DIR=cache_dir)
    env.pop("POLYSHADE_COMPILE_JOBS", None)
    if compile_jobs is not None:
        env["POLYSHADE_COMPILE_JOBS"] = str(compile_jobs)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", CHILD % {"threads": threads}], env=env, capture_output=True,
                          text=True, cwd=common.REPO_ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"JIT child failed: {proc.stderr[-2000:]}")
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("JSON")][-1]
    data = json.loads(line[4:])
    data["process_wall_s"] = wall
    return data


# Cold processes a run: one moved by up to 2 s with the machine's other load (9.3-11.5 s over six
# full runs of nearly the same code on 2026-12-13).
COLD_RUNS = 3


def run(threads=common.DEFAULT_THREADS):
    pairs, serial = [], []
    for _ in range(COLD_RUNS):
        with tempfile.TemporaryDirectory(prefix="polyshade-jit-") as cache:
            pairs.append((_child(cache, threads), _child(cache, threads)))
        with tempfile.TemporaryDirectory(prefix="polyshade-jit-serial-") as cache:
            serial.append(_child(cache, threads, compile_jobs=1))
    pairs.sort(key=lambda pair: pair[0]["process_wall_s"])
    cold, warm = pairs[len(pairs) // 2]
    cold_walls = [c["process_wall_s"] for c, _ in pairs]
    warm_walls = sorted(w["process_wall_s"] for _, w in pairs)
    serial.sort(key=lambda c: c["process_wall_s"])
    serial_walls = [c["process_wall_s"] for c in serial]
    common.log(f"  jit: cold process {cold['process_wall_s']:.1f} s ({min(cold_walls):.1f}-{max(cold_walls):.1f}), "
               f"in one process {serial[len(serial) // 2]['process_wall_s']:.1f} s, "
               f"warm-cache process {warm['process_wall_s']:.1f} s")
    return {"cold": cold, "warm_cache": warm, "cold_walls_s": cold_walls, "warm_walls_s": warm_walls,
            "serial": serial[len(serial) // 2], "serial_walls_s": serial_walls}


def table(result):
    cold, warm = result["cold"], result["warm_cache"]
    serial = result.get("serial")
    runs = len(result.get("cold_walls_s", ()))

    def row(step, key, cold_second="-", warm_second="-"):
        cells = [step, f"{cold[key]:.2f}", cold_second, f"{warm[key]:.2f}", warm_second]
        return cells + ([f"{serial[key]:.2f}"] if serial else [])

    rows = [row("import polyshade pipeline", "import_s")]
    if "prepare_s" in cold:
        rows.append(row("mesh normals (on an empty cache: compiling every kernel)", "prepare_s"))
    for mode in cold["modes"]:
        c, w = cold["modes"][mode], warm["modes"][mode]
        cells = [f"first `{mode}` frame (256x256, ico3)", f"{c['first_s']:.2f}", f"{c['second_s'] * 1e3:.1f} ms",
                 f"{w['first_s']:.2f}", f"{w['second_s'] * 1e3:.1f} ms"]
        rows.append(cells + ([f"{serial['modes'][mode]['first_s']:.2f}"] if serial else []))
    rows.append(row("whole process (wall)", "process_wall_s"))
    if runs > 1:
        cw, ww = result["cold_walls_s"], result["warm_walls_s"]
        cells = [f"whole process, all {runs} runs (wall)", f"{min(cw):.2f}-{max(cw):.2f}", "-",
                 f"{min(ww):.2f}-{max(ww):.2f}", "-"]
        if serial:
            sw = result["serial_walls_s"]
            cells.append(f"{min(sw):.2f}-{max(sw):.2f}")
        rows.append(cells)
    header = ["step", "empty cache: s", "then again", "filled cache: s", "then again"]
    if serial:
        header.append("empty cache, one process (POLYSHADE_COMPILE_JOBS=1): s")
    return markdown_table(header, rows)
