"""Shared pieces of the benchmark suite: provenance, timing, scenes, tables, files.

Timing rules (the machine is a shared, noisy 2-core box):

- every figure is a median of repeated runs, after one untimed warm-up run of the same call;
- a ratio (polyshade / llvmpipe, 1 thread / 2 threads) comes from runs interleaved in the same
  loop, A B A B ..., so that a slow spell of the machine hits both sides alike;
- frame time is the wall time of `render_frame` with the mesh prepared once (`mesh.shading(...)`
  called before timing), JIT compile excluded (all kernels are compiled or loaded from the cache
  by a warm-up before anything is timed; compile time itself is measured in `benchmarks.jit`);
- the thread count is always passed explicitly (`render_frame(threads=n)`, that frame only).
"""
import datetime
import gc
import json
import math
import os
import platform
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
MODES = ("none", "flat", "gouraud", "phong")
LIT_MODES = ("flat", "gouraud", "phong")
DEFAULT_THREADS = max(1, min(2, os.cpu_count() or 1))


# --------------------------------------------------------------------------------------------------
# Provenance


def _cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git_revision():
    """Short commit of the repository polyshade is imported from, and whether its polyshade/ differs."""
    import polyshade

    root = Path(polyshade.__file__).resolve().parents[1]
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                             text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "polyshade"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return f"{rev}{' (polyshade/ modified in the work tree)' if dirty else ''}" if rev else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def child_env(**overrides):
    """os.environ for a child process that must run the polyshade this process measures.

    A console script or `python -m polyshade` would otherwise import whichever polyshade its
    interpreter has installed: run from a work tree or a worktree of another commit, the children
    would time other code than the provenance names. The measured package's folder goes first on
    PYTHONPATH, as polyshade.precompile does for its compile helper.

    PYTHONDONTWRITEBYTECODE is dropped: with it, every child compiles polyshade's modules from
    source (42 ms of a warm bunny render here, 20 alternated runs), where an installed copy has them
    compiled (`pip install .` writes the .pyc files); so the children write them once and reuse them.
    """
    import polyshade

    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    root = str(Path(polyshade.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    env.update(overrides)
    return env


_PROVENANCE = None


def provenance(command=None):
    """dict of what a result depends on: date, machine, versions, the exact command."""
    global _PROVENANCE
    if _PROVENANCE is None:
        import numba

        import polyshade

        _PROVENANCE = {
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
            "cpu": _cpu_model(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "numba": numba.__version__,
            "polyshade": f"{polyshade.__version__}, git {_git_revision()}, from {Path(polyshade.__file__).parent}",
            "platform": platform.platform(),
            "load average at start (1, 5, 15 min)": ", ".join(f"{x:.2f}" for x in os.getloadavg()),
            "command": command or " ".join(shlex.quote(a) for a in [Path(sys.executable).name, *sys.argv]),
        }
    return dict(_PROVENANCE)


def set_command(command):
    """Record the exact command line (run.py calls this first)."""
    global _PROVENANCE
    _PROVENANCE = None
    provenance(command)


def provenance_markdown(extra=None):
    """The header every Markdown results file starts with."""
    p = provenance()
    if extra:
        p.update(extra)
    lines = ["| provenance | |", "|---|---|"]
    lines += [f"| {k} | `{v}` |" if k == "command" else f"| {k} | {v} |" for k, v in p.items()]
    return "\n".join(lines) + "\n"


def provenance_comment(extra=None):
    """The same header as '# key: value' lines, for CSV files."""
    p = provenance()
    if extra:
        p.update(extra)
    return "".join(f"# {k}: {v}\n" for k, v in p.items())


# --------------------------------------------------------------------------------------------------
# Timing


def median(values):
    return float(np.median(np.asarray(values, dtype=np.float64))) if len(values) else math.nan


def time_call(fn, repeats, warmup=1):
    """[seconds] of `repeats` calls of fn() after `warmup` untimed calls; also returns the last result."""
    result = None
    for _ in range(warmup):
        result = fn()
    gc.collect()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return times, result


def time_interleaved(fns, repeats, warmup=1, keep_results=True):
    """{name: [seconds]} of the callables in `fns` (dict), run in turn in each of `repeats` rounds.

    The order within a round rotates so that no side always runs first (caches, turbo, other load).
    Returns (times, last results); with keep_results=False the results are dropped as they come
    (many large frames would not fit in memory), and only the warm-up's are returned.
    """
    names = list(fns)
    results = {}
    for _ in range(warmup):
        for name in names:
            results[name] = fns[name]()
    gc.collect()
    times = {name: [] for name in names}
    for r in range(repeats):
        order = names[r % len(names):] + names[:r % len(names)]
        for name in order:
            t0 = time.perf_counter()
            result = fns[name]()
            times[name].append(time.perf_counter() - t0)
            if keep_results:
                results[name] = result
            del result
    return times, results


# --------------------------------------------------------------------------------------------------
# Scenes and meshes


def make_scene(mode, width, height, eye=(0.0, 0.0, 3.0), **extra):
    """SPEC's default scene with an explicit eye (no auto-framing: every tessellation sees the same
    camera), the given mode and size."""
    from polyshade.scene import load_scene

    data = {"mode": mode, "width": int(width), "height": int(height), "camera": {"eye": list(eye)}}
    data.update(extra)
    return load_scene(data)


def prepare_mesh(vertices, triangles, scene=None):
    """A polyshade Mesh with its ShadingMesh built (for the options `scene` renders with), so that
    timing a frame measures the frame and not the one-off mesh preparation."""
    from polyshade.mesh import Mesh

    mesh = Mesh.from_arrays(vertices, triangles)
    normals = scene.normals if scene is not None else "mean"
    crease = scene.crease_angle if scene is not None else None
    cull = scene.cull if scene is not None else "auto"
    mesh.shading(normals, crease, orient_outward=(cull == "auto"))
    return mesh


def render_timer(mesh, scene, threads, keep_depth=False):
    """What a timed frame is: the prepared mesh rendered into the finished 8-bit framebuffer
    (render_frame(output="uint8"): transform, cull, clip, raster, shade, quantise), the same job
    llvmpipe's timed frame does into its RGBA8 framebuffer, and the one `polyshade render` and
    polyshade.render() do for an image: keep_depth=False, so that Phong (and Gouraud with few
    triangles for its pixels) keep their depth buffer a band at a time, in the cache, and hand out
    none. keep_depth=True times the frame with the whole depth buffer kept (Frame.depth), as the
    peers table shows beside it. Error figures use separate renders."""
    from polyshade.pipeline import render_frame

    return lambda: render_frame(mesh, scene, threads=threads, output="uint8", keep_depth=keep_depth)


def warm_up_kernels(threads=DEFAULT_THREADS):
    """Render every mode once at a tiny size so that each kernel is compiled / loaded before timing."""
    from polyshade.primitives import icosphere

    mesh = prepare_mesh(*icosphere(2))
    from polyshade.pipeline import render_frame

    t0 = time.perf_counter()
    for mode in MODES:
        for size in ((64, 64), (48, 32)):
            render_frame(mesh, make_scene(mode, *size), threads=threads)
    return time.perf_counter() - t0


def stage_medians(frames_stats):
    """{stage: median seconds} over a list of stats dicts (keys as render_frame reports them)."""
    keys = []
    for st in frames_stats:
        for k in st.get("seconds", {}):
            if k not in keys:
                keys.append(k)
    return {k: median([st["seconds"].get(k, 0.0) for st in frames_stats]) for k in keys}


class StatsRecorder:
    """Wraps a render callable, keeping every frame's stats (for per-stage medians).

    Adds the stage "other": the call's wall time less the stages render_frame reports (what lies
    between and after them: statistics, buffer allocation outside a timed stage, ...).
    """

    def __init__(self, fn):
        self.fn = fn
        self.stats = []

    def __call__(self):
        t0 = time.perf_counter()
        frame = self.fn()
        wall = time.perf_counter() - t0
        st = dict(frame.stats)
        seconds = dict(st.get("seconds", {}))
        seconds["other"] = max(0.0, wall - sum(seconds.values()))
        st["seconds"] = seconds
        self.stats.append(st)
        return frame

    def reset(self):
        self.stats = []


def timed_render(mesh, scene, threads, repeats, warmup=1):
    """(median frame seconds, [seconds], {stage: median seconds}, last Frame)."""
    rec = StatsRecorder(render_timer(mesh, scene, threads))
    for _ in range(warmup):
        rec()
    rec.reset()
    times, frame = time_call(rec, repeats, warmup=0)
    return median(times), times, stage_medians(rec.stats), frame


# --------------------------------------------------------------------------------------------------
# Fits


def loglog_slope(x, y):
    """Least-squares slope of log y against log x (the growth exponent), NaN with < 2 points."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def linear_fit(x, y):
    """(intercept, slope) of the least-squares line y = a + b x (NaN with < 2 points)."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if len(x) < 2:
        return math.nan, math.nan
    b, a = np.polyfit(x, y, 1)
    return float(a), float(b)


# --------------------------------------------------------------------------------------------------
# Tables and files


def fmt(value, digits=2):
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    if isinstance(value, (int, np.integer)):
        return f"{int(value):,}"
    if not math.isfinite(value):
        return "inf" if value == math.inf else ("-" if math.isnan(value) else str(value))
    return f"{value:.{digits}f}"


def fmt_ms(seconds, digits=1):
    return "-" if seconds is None or not math.isfinite(seconds) else f"{seconds * 1e3:.{digits}f}"


def short_count(n):
    n = int(n)
    if n >= 1_000_000:
        return f"{n / 1e6:.1f}M".replace(".0M", "M")
    if n >= 1000:
        return f"{n / 1e3:.1f}k".replace(".0k", "k")
    return str(n)


def markdown_table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out) + "\n"


def write_csv(path, header, rows, extra=None):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        f.write(provenance_comment(extra))
        f.write(",".join(header) + "\n")
        for row in rows:
            f.write(",".join("" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v)) for v in row) + "\n")


def write_json(path, data, extra=None):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    p = provenance()
    if extra:
        p.update(extra)

    def default(o):
        if isinstance(o, (np.integer,)):
            return int(o)
        if isinstance(o, (np.floating,)):
            return float(o)
        if isinstance(o, np.ndarray):
            return o.tolist()
        raise TypeError(type(o))

    with open(path, "w") as f:
        json.dump({"provenance": p, "data": data}, f, indent=1, default=default, allow_nan=True)


@dataclass
class Config:
    """What a run does: sizes, repeats and sweeps of each part (quick or full)."""

    name: str
    repeats: int
    accuracy_sizes: tuple
    ico_levels: tuple
    uv_sweep: tuple            # (n_lat, n_lon)
    ellipsoid_levels: tuple
    torus_sweep: tuple         # (n_major, n_minor)
    heatmaps: tuple            # (surface, mesh label, mode)
    scaling_size: tuple
    tri_sweep: tuple           # uv_sphere n_lat (n_lon = 2 n_lat): 4 n (n - 1) triangles
    scaling_modes: tuple
    res_sweep: tuple
    res_mesh_level: int
    overdraw_layers: tuple
    overdraw_size: tuple
    thread_counts: tuple
    thread_repeats: int        # the 1-vs-2-thread comparison's rounds
    thread_partner: bool       # also time two 1-thread frames at once, in two processes (benchmarks/partner.py)
    peer_scenes: tuple         # (label, mesh kind, mesh arg, mode, width, height)
    peer_thread_scenes: tuple
    peer_repeats: int
    jit: bool


def log(msg):
    print(msg, flush=True)
