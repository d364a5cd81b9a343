"""JIT compile time, measured apart from every frame time.

A fresh Python process with NUMBA_CACHE_DIR set to a new, empty temporary folder renders each mode
once (cold: compiles every kernel it needs), then once more (warm); a second fresh process with the
same, now filled, cache does the same (loading from the cache). That pair runs COLD_RUNS times,
each with its own empty folder; reported is the pair whose cold process took the median wall
time (the import time, each mode's first frame, compile or cache load + frame, and its second
frame), and the range of all of them.
"""
import json
import os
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
mesh.shading("mean", None, orient_outward=True)
out = {"import_s": t_import, "modes": {}}
for mode in ("none", "flat", "gouraud", "phong"):
    scene = load_scene({"mode": mode, "width": 256, "height": 256, "camera": {"eye": [0, 0, 3]}})
    t = time.perf_counter(); render_frame(mesh, scene, threads=%(threads)d); first = time.perf_counter() - t
    t = time.perf_counter(); render_frame(mesh, scene, threads=%(threads)d); second = time.perf_counter() - t
    out["modes"][mode] = {"first_s": first, "second_s": second}
out["total_s"] = time.perf_counter() - t0
print("JSON" + json.dumps(out))
"""


def _child(cache_dir, threads):
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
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
    pairs = []
    for _ in range(COLD_RUNS):
        with tempfile.TemporaryDirectory(prefix="polyshade-jit-") as cache:
            pairs.append((_child(cache, threads), _child(cache, threads)))
    pairs.sort(key=lambda pair: pair[0]["process_wall_s"])
    cold, warm = pairs[len(pairs) // 2]
    cold_walls = [c["process_wall_s"] for c, _ in pairs]
    warm_walls = sorted(w["process_wall_s"] for _, w in pairs)
    common.log(f"  jit: cold process {cold['process_wall_s']:.1f} s ({min(cold_walls):.1f}-{max(cold_walls):.1f}), "
               f"warm-cache process {warm['process_wall_s']:.1f} s")
    return {"cold": cold, "warm_cache": warm, "cold_walls_s": cold_walls, "warm_walls_s": warm_walls}


def table(result):
    cold, warm = result["cold"], result["warm_cache"]
    rows = [["import polyshade pipeline", f"{cold['import_s']:.2f}", "-", f"{warm['import_s']:.2f}", "-"]]
    for mode in cold["modes"]:
        c, w = cold["modes"][mode], warm["modes"][mode]
        rows.append([f"first `{mode}` frame (256x256, ico3)", f"{c['first_s']:.2f}", f"{c['second_s'] * 1e3:.1f} ms",
                     f"{w['first_s']:.2f}", f"{w['second_s'] * 1e3:.1f} ms"])
    rows.append(["whole process (wall)", f"{cold['process_wall_s']:.2f}", "-", f"{warm['process_wall_s']:.2f}", "-"])
    if len(result.get("cold_walls_s", ())) > 1:
        cw, ww = result["cold_walls_s"], result["warm_walls_s"]
        rows.append([f"whole process, all {len(cw)} runs (wall)", f"{min(cw):.2f}-{max(cw):.2f}", "-",
                     f"{min(ww):.2f}-{max(ww):.2f}", "-"])
    return markdown_table(["step", "empty cache: s", "then again", "filled cache: s", "then again"], rows)
