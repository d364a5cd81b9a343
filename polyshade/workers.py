"""Threads: how a frame's kernels share the cores.

A parallel stage is a serial Numba kernel compiled with ``nogil=True`` that takes ``(part, n_parts,
...)`` and touches only its part of the output (a band of rows, a range of faces). ``run_parts``
calls it for every part, from a small pool of Python threads plus the calling one; the kernels
release the GIL, so the parts run at the same time. Which rows or faces form a part depends only
on ``n_parts``, never on which thread ran it, so results do not depend on the thread count.

Why not Numba's ``prange``: Numba compiles a prange loop's body twice (the function's own
type inference, then the gufunc it outlines the loop into, with an unsigned index, so every helper
the body calls gets a second specialisation) and then lowers the gufunc through its parfor
passes. Measured on the edge walker, the shade stage, the triangle classifier and the vertex
lighting, that was about 3.5 s of an 11 s first-run compile; a serial kernel compiles once.
Part kernels are compiled with ``error_model="numpy"``, the model Numba gave them as prange
bodies (a division by zero gives inf or NaN, with no check and raise at each division), so their
results are what they were.

The thread count is a per-calling-thread setting (``threads(n)``), like Numba's own, so that
renders running in several threads at once (the explorer's server) each keep theirs.
"""

from __future__ import annotations

import contextlib
import os
import threading
from concurrent.futures import ThreadPoolExecutor

_setting = threading.local()
_pools: dict[int, ThreadPoolExecutor] = {}
_pools_lock = threading.Lock()
_default = None


def available_threads() -> int:
    """The default thread count: NUMBA_NUM_THREADS when set, else the cores this process may use."""
    from numba import config

    return max(1, int(config.NUMBA_NUM_THREADS))


def set_default_threads(n: int) -> None:
    """The thread count of every later frame that does not ask for one (batch workers use this)."""
    global _default
    _default = max(1, int(n))


def current_threads() -> int:
    """How many threads the calling thread's frames use now."""
    n = getattr(_setting, "n", None)
    if n is not None:
        return n
    return _default if _default is not None else available_threads()


@contextlib.contextmanager
def threads(n: int | None):
    """Use `n` threads (None: the default) for the kernels this thread runs inside the block."""
    previous = getattr(_setting, "n", None)
    _setting.n = None if n is None else max(1, int(n))
    try:
        yield
    finally:
        _setting.n = previous


def parts_for(n_items: int, min_items_per_part: int) -> int:
    """How many parts to split n_items into: one per current thread, but none smaller than
    min_items_per_part (at least 1). Handing a part to another thread and waiting for it costs
    about 0.1 ms here, more than a small part's work: a 512x512 frame of 80 triangles took
    2.5 ms on 2 threads against 1.8 ms on one before its kernels ran small work in one part."""
    return max(1, min(current_threads(), n_items // max(1, min_items_per_part)))


def _pool(n_workers: int) -> ThreadPoolExecutor:
    with _pools_lock:
        pool = _pools.get(n_workers)
        if pool is None:
            pool = _pools[n_workers] = ThreadPoolExecutor(max_workers=n_workers, thread_name_prefix="polyshade")
        return pool


def _forget_pools_after_fork():
    # A forked child (multiprocessing's default on Linux: the batch executor) inherits the pools
    # but not their threads; submitting to them would wait forever.
    _pools.clear()


if hasattr(os, "register_at_fork"):  # POSIX; Windows has no fork
    os.register_at_fork(after_in_child=_forget_pools_after_fork)


def _run_range(kernel, parts, n_parts, args):
    for part in parts:
        kernel(part, n_parts, *args)


def run_parts(kernel, n_parts: int, *args) -> None:
    """Call kernel(part, n_parts, *args) for part in range(n_parts), on current_threads() threads.

    Part p runs on thread p % threads (the calling thread takes parts 0, threads, ...; all of them
    when the pool refuses work during interpreter shutdown). Returns when every part is done; an
    exception in any part is raised here.
    """
    n_threads = min(current_threads(), n_parts)
    if n_threads <= 1:
        _run_range(kernel, range(n_parts), n_parts, args)
        return
    pool = _pool(n_threads - 1)
    futures, own = [], [range(0, n_parts, n_threads)]
    for first in range(1, n_threads):
        parts = range(first, n_parts, n_threads)
        try:
            futures.append(pool.submit(_run_range, kernel, parts, n_parts, args))
        except RuntimeError:
            # The pool takes no more work once the interpreter shuts down, while a daemon thread
            # (the explorer's server) may still be rendering: do those parts here.
            own.append(parts)
    try:
        for parts in own:
            _run_range(kernel, parts, n_parts, args)
    finally:
        for future in futures:
            future.result()
