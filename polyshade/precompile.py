"""Compile the kernels a render needs before it needs them: on a cold cache, in two processes.

Numba compiles one function at a time, under a lock held for the whole process, so a first run on
a fresh install used one core for the 9-11 s it spent compiling (issue 8's budget is 10 s). The
kernels are independent of each other, though, and Numba's on-disk cache (``cache=True``) is shared
between processes. So, when a render finds that the kernels below are not in the cache yet, it
starts one more Python process that compiles part of them into the cache while this process
compiles the rest; the render then loads the other process's kernels from the cache.

What is compiled is PLAN: every kernel the pipeline calls from Python in a frame of each mode that
does not clip (a clipping frame compiles its clipper and build_draw_list when it first clips),
each with the one signature the pipeline gives it (pipeline.py passes every kernel its arrays the
same way, so each kernel compiles once). tests/test_precompile.py renders every mode in a fresh process and
checks that PLAN is exactly what the renders compile; when a kernel's arguments change, it fails
and prints the line to put here. A signature that has drifted costs time, never correctness: the
dispatcher then compiles the signature the frame needs, as it always did.

When anything here cannot work (no JIT, no cache, no second core, a child process that fails), the
render goes on and compiles what it needs on first use.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import threading

# (kernel, its argument types, seconds it took to compile here: the weight that splits the plan).
# Types: i8/i32/i64/u8/u64/f64/bool scalars; an array is a dtype with [ndim], C-contiguous, and "ro"
# when read-only (the mesh's arrays are). The seconds were measured in one process compiling PLAN in
# order on this 2-core VM (2026-12-13 22:40, 12.4 s in all; the session before measured 11.9 s with
# build_draw_list_part, which frames that clip nothing no longer call); a kernel's callees count
# with the first kernel to call them.
PLAN = (
    ("normals.face_normals", "f64[2]ro i32[2]ro f64[2] f64[2]", 0.6),
    ("normals.welded_vertex_sums", "i32[1] f64[2] f64[2] f64[2] f64[1] i64[1]", 0.15),
    ("normals.number_by_first_use", "i32[1] i32[1] i64[1] i64[1] i32[1]", 0.1),
    ("normals.gather_rows", "f64[2]ro i64[1] f64[2]", 0.1),
    ("normals.normalize_rows", "f64[2] f64[1]ro f64[2] bool[1]", 0.1),
    ("normals.signed_volume_sum", "f64[2]ro i32[2]ro f64[1]", 0.15),
    ("topology.weld_bits", "u64[2] i32[1] i32[1] i32[1]", 0.15),
    ("topology.closed_surface", "i32[2] i64[1] i64[1] i64[1] i32[1] i32[1] i64[1]", 0.3),
    ("objtext.count_lines", "u8[1]ro", 0.1),
    ("objtext.scan_plain_obj", "u8[1]ro f64[2] f64[2] i32[1] i32[1] i32[1]", 1.6),
    ("clip.project_vertices_part", "i64 i64 f64[1]ro f64[2] i64 i64 f64 f64 f64[1] i64[1] u8[1] u8[1]", 0.45),
    ("clip.classify_triangles_part",
     "i64 i64 f64[2]ro f64[2] f64[2] i64[2] u8[1] i32[2]ro bool i64 i64 i64 i8[1] i8[1] i32[2] i64[2] f64[2] f64 i64 "
     "f64[2] bool i32[2] i32[1] i8[1] i32[2] u8[1]",
     1.2),
    ("edgewalk.raster_rows",
     "i64 i64 i32[1] i64 i64 f64[2] i64[2] f64[2] i64[2] f64[2]ro f64[2]ro f64[2] f64[2] i32[2] i8[1] i32[2] "
     "bool bool f64[2] i32[2] f64[3] i64 bool f64[1] u8[2] f64[2] f64[1]", 4.0),
    ("bands.bin_triangles_part", "i64 i64 i32[2] i32[1] i64[2] i32[1] i64[3]", 0.15),
    ("shade.resolve_band", "i64 i64 i64 i32[2] f64[3] i64 f64[2] u8[2] f64[1] bool f64[3] u8[3]", 0.4),
    ("shade.phong_rows",
     "i64 i64 i32[2] f64[3] i64 i64 i64 i64 f64[2] i32[1] i8[1] f64[2]ro f64[1] f64[2] f64[1] bool f64[3] u8[3] "
     "bool f64[3] f64[1]", 2.05),
    ("spin.spin_until_changed", "i64[1] i64 i64 i64 i64 i64[1] i64", 0.4),
    ("lighting.illuminate_points_part",
     "i64 i64 f64[2]ro f64[2]ro f64[2]ro bool f64[1] f64[2] bool u8[1] f64[2] u8[2] f64[2] i64[2] i32[2]ro i32[1] "
     "i8[1]", 0.55),
)

# Kernels compiled in the same process as another because they share a large callee, which each
# process would otherwise compile again: the illumination model (lighting.illuminate_columns, 0.8 s).
COMPILE_WITH = {"lighting.illuminate_points_part": "shade.phong_rows"}

# What the child costs before it compiles anything beyond what this process pays as well: starting
# Python and importing Numba and the kernels (Numba's first-compile set-up falls on both). 0.6 s
# made this process finish 0.4-0.8 s after the child, 0.2 s 0.05-0.5 s after it (three cold
# runs each, 2026-12-13).
CHILD_START_S = 0.2

_SCALARS = {"i8": "int8", "i32": "int32", "i64": "int64", "u8": "uint8", "u64": "uint64", "f64": "float64",
            "bool": "boolean"}

_done = False
_lock = threading.Lock()


def argument_types(text: str) -> tuple:
    """The numba types a PLAN signature string names, in order."""
    from numba.core import types

    result = []
    for token in text.split():
        readonly = token.endswith("ro")
        name, _, dims = token.removesuffix("ro").partition("[")
        dtype = getattr(types, _SCALARS[name])
        result.append(types.Array(dtype, int(dims.rstrip("]")), "C", readonly=readonly) if dims else dtype)
    return tuple(result)


def signature_text(argtypes) -> str:
    """The PLAN string of a tuple of numba types (the inverse of argument_types)."""
    from numba.core import types

    names = {getattr(types, numba_name): short for short, numba_name in _SCALARS.items()}
    tokens = []
    for t in argtypes:
        if isinstance(t, types.Array):
            if t.layout != "C":
                raise ValueError(f"{t}: PLAN holds C-contiguous arrays only")
            tokens.append(f"{names[t.dtype]}[{t.ndim}]" + ("" if t.mutable else "ro"))
        else:
            tokens.append(names[t])
    return " ".join(tokens)


def kernel(name: str):
    """The dispatcher PLAN's `name` ("module.function" under polyshade.kernels) refers to."""
    module, _, function = name.partition(".")
    return getattr(importlib.import_module(f"polyshade.kernels.{module}"), function)


def ensure_compiled(jobs: int | None = None) -> None:
    """Before this process's first render: compile the PLAN kernels the cache lacks, sharing the work
    with a second process when jobs is 2. jobs: 1 or 2; by default the environment's
    POLYSHADE_COMPILE_JOBS, else 2 when the process may use two cores or more. Once per process;
    later calls return at once."""
    global _done
    if _done:
        return
    with _lock:
        if _done:
            return
        try:
            missing = missing_kernels()
            if missing:
                compile_kernels(missing, jobs if jobs is not None else default_jobs())
        except Exception:
            pass  # only a head start: the render compiles what it needs (and reports what fails) itself
        finally:
            _done = True


def default_jobs() -> int:
    """Processes a cold-cache compile uses: POLYSHADE_COMPILE_JOBS (1 or 2) when set to one of
    those, else 2 when this process may use two cores or more, else 1."""
    setting = os.environ.get("POLYSHADE_COMPILE_JOBS", "").strip()
    if setting in ("1", "2"):
        return int(setting)
    return min(2, _usable_cores())


def missing_kernels() -> list[str]:
    """The PLAN kernels that are neither compiled in this process nor in the on-disk cache (by the
    presence of their cache index file). Empty without JIT or when the cache cannot be inspected."""
    missing = []
    for name, signature, _ in PLAN:
        dispatcher = kernel(name)
        index = _cache_index(dispatcher)
        if index is None:
            return []  # NUMBA_DISABLE_JIT (plain functions), caching off, or a Numba this does not know
        if argument_types(signature) in dispatcher.overloads or os.path.exists(index):
            continue
        missing.append(name)
    return missing


def compile_kernels(names, jobs: int) -> dict:
    """Compile the PLAN kernels `names`: with jobs >= 2, split by PLAN's weights between a child
    process that writes them to the on-disk cache and this one, compiling at the same time. Returns
    {"here": [...], "child": [...], "child_ok": bool}; a child that fails leaves its kernels to be
    compiled on first use."""
    weights = {name: seconds for name, _, seconds in PLAN}
    here, child = split_by_weight(list(names), weights) if jobs >= 2 and len(names) > 1 else (list(names), [])
    process = _start_child(child) if child else None
    if process is None:
        here, child = list(names), []
    try:
        for name in here:
            kernel(name).compile(argument_types(_signature(name)))
    finally:
        child_ok = process is None or _wait(process)
    return {"here": here, "child": child, "child_ok": child_ok}


def split_by_weight(names, weights, with_=None, head_start=CHILD_START_S) -> tuple[list, list]:
    """(here, child): `names` in two lists whose weights (plus the child's head_start) sum as evenly
    as a greedy heaviest-first split makes them. A name in `with_` (COMPILE_WITH by default) goes
    where its partner goes, when the partner is among `names`."""
    with_ = COMPILE_WITH if with_ is None else with_
    units = {}
    for name in names:
        partner = with_.get(name)
        units.setdefault(partner if partner in names else name, []).append(name)
    groups = ([], [])
    sums = [0.0, head_start]
    for unit in sorted(units.values(), key=lambda unit: -sum(weights[n] for n in unit)):
        lighter = 0 if sums[0] <= sums[1] else 1
        groups[lighter].extend(unit)
        sums[lighter] += sum(weights[n] for n in unit)
    return groups


def _signature(name: str) -> str:
    return next(signature for plan_name, signature, _ in PLAN if plan_name == name)


def _cache_index(dispatcher):
    """The path of a dispatcher's cache index file (Numba's private layout), or None."""
    try:
        return dispatcher._cache._cache_file._index_path
    except AttributeError:
        return None


def _usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _start_child(names):
    """A Python process compiling `names` into the cache, or None when one cannot be started. It
    imports this very package (its folder goes first on PYTHONPATH) and inherits NUMBA_CACHE_DIR."""
    if not sys.executable or getattr(sys, "frozen", False):
        return None  # no interpreter to start (a frozen app's executable is the app itself)
    package_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
    try:
        return subprocess.Popen([sys.executable, "-m", "polyshade.precompile", *names], env=env,
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    except OSError:
        return None


# Seconds to wait for the child after this process's own share: its share takes about 6 s here.
CHILD_TIMEOUT_S = 300


def _wait(process) -> bool:
    """Whether the child finished its kernels; one that hangs is stopped after CHILD_TIMEOUT_S."""
    try:
        process.communicate(timeout=CHILD_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        return False
    except BaseException:
        process.kill()  # interrupted (Ctrl-C): do not leave a compiler running behind
        process.wait()
        raise
    return process.returncode == 0


def main(argv) -> int:
    """`python -m polyshade.precompile`: fill the cache with the PLAN kernels it lacks, in two
    processes as a first render would (a container's build step, say). With kernel names (how
    compile_kernels starts its child): compile just those, in this process."""
    if not argv:
        missing = missing_kernels()
        if missing:
            compile_kernels(missing, default_jobs())
        return 0
    for name in argv:
        kernel(name).compile(argument_types(_signature(name)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
