"""Threads: how a frame's kernels share the cores.

A parallel stage is a serial Numba kernel compiled with ``nogil=True`` that takes ``(part, n_parts,
...)`` and touches only its part of the output (a band of rows, a range of faces). ``run_parts``
calls it for every part, from a small pool of Python threads plus the calling one; the kernels
release the GIL, so the parts run at the same time. Which rows or faces form a part depends only
on ``n_parts``, never on which thread ran it, so results do not depend on the thread count. Each
thread takes the next part not yet taken until none is left (run_parts), rather than a fixed
share: a pool thread that wakes late does fewer parts instead of holding the stage up.

Waiting: this machine is a VM whose idle vCPU halts, and a thread that blocks (on a lock, a
condition or the GIL) ran again only 0.15-0.45 ms after it was woken, several times a frame. So
the pool's threads (a _Crew) poll for their next job for a while with the GIL released before they
block, and so does the calling thread for the pool's last parts (kernels/spin.py); and the pool
thread that ends a run signals it, and starts a posted part, only while the other thread holds no
GIL to block on (LINGER_SECONDS). The pool thread's start of a stage's part fell from 0.25-0.44 to
about 0.05 ms after the post (ico6 at 3840x2160, mode none, two threads).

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

import collections
import contextlib
import functools
import os
import threading
import time

import numpy as np

_setting = threading.local()
_pools: dict[int, _Crew] = {}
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


# How long a pool thread polls for its next part after one, and the calling thread for the pool's
# last parts, before blocking (kernels/spin.py: a blocked thread here takes 0.15-0.45 ms to run
# again). Longer than the Python between a frame's stages and than a band of its raster, which is
# what they wait out; a thread that has nothing to do blocks after that.
POLL_SECONDS = 0.002
# How long a pool thread goes on polling once a job is posted, before it asks for the GIL: about
# the Python the posting thread runs before its own part's kernel releases the GIL. A thread that
# asks for the GIL while another holds it blocks, and ran again 0.15-0.25 ms later here (the
# pool thread started a stage's part 0.2-0.25 ms after it was posted, where it had polled).
LINGER_SECONDS = 40e-6
_LINE = 8  # int64 counters a 64-byte line apart: two threads' counters never share one
_NO_SIGNAL = np.zeros(0, np.int64)


class _Crew:
    """n_workers daemon threads, each doing the jobs posted to it, in turn; between jobs a thread
    polls for the next for POLL_SECONDS (the GIL released), then blocks until one is posted.

    A job that returns an int64 array asks for a signal: its element 0 is incremented once the
    thread has released the GIL to poll for its next job (kernels/spin.py), so that the thread
    polling the array for the job's end does not block on the GIL; when the next job is already
    there, at once, with the GIL held."""

    def __init__(self, n_workers: int):
        self._posted = np.zeros(n_workers * _LINE, np.int64)  # [i * _LINE]: jobs posted to thread i
        self._jobs = [collections.deque() for _ in range(n_workers)]
        self._ready = [threading.Condition(threading.Lock()) for _ in range(n_workers)]
        self._next = 0
        poll_until_changed(self._posted, 0, 0, 0.0)  # the polling kernel loaded (or compiled) before use
        self.threads = [threading.Thread(target=self._work, args=(i,), name=f"polyshade-{i}", daemon=True)
                        for i in range(n_workers)]
        for thread in self.threads:
            thread.start()

    def submit(self, job) -> None:
        """Have the next thread (in turn) call job() once it is done with what it was given before."""
        i = self._next
        self._next = (i + 1) % len(self._jobs)
        with self._ready[i]:
            self._jobs[i].append(job)
            self._posted[i * _LINE] += 1
            self._ready[i].notify()

    def rest(self) -> None:
        """Have every thread that polls for a job stop polling and block until one is posted."""
        for i, ready in enumerate(self._ready):
            with ready:
                self._posted[i * _LINE] += 1  # seen by the polling thread, which then finds no job

    def _work(self, i: int) -> None:
        jobs, ready, slot = self._jobs[i], self._ready[i], i * _LINE
        seen, owed = 0, _NO_SIGNAL
        while True:
            if not jobs:
                poll_until_changed(self._posted, slot, seen, POLL_SECONDS, LINGER_SECONDS, owed)
            elif owed.shape[0]:
                owed[0] += 1
            owed = _NO_SIGNAL
            with ready:
                while not jobs:
                    ready.wait()
                job = jobs.popleft()
                seen = int(self._posted[slot])
            signal = job()  # _Run.do_parts keeps a kernel's exception for the thread that waits on it
            if isinstance(signal, np.ndarray):
                owed = signal
            del job, signal  # nor keep the frame's arrays alive while idle (scratch.py reuses them once free)


def rest() -> None:
    """Have the pool threads of every thread count stop polling for work now (they poll for
    POLL_SECONDS after their last part, a core each) and block until given more: for a program
    about to time other code that wants every core (the benchmarks' peer renderer)."""
    with _pools_lock:
        crews = list(_pools.values())
    for crew in crews:
        crew.rest()


def _pool(n_workers: int) -> _Crew:
    with _pools_lock:
        pool = _pools.get(n_workers)
        if pool is None:
            pool = _pools[n_workers] = _Crew(n_workers)
        return pool


_polls_per_second = None


def poll_until_changed(counter, index: int, seen: int, seconds: float, linger_seconds: float = 0.0,
                       signal=_NO_SIGNAL) -> bool:
    """Whether counter[index] (int64 array) came to differ from `seen` within about `seconds`, polled
    with the GIL released, and polling on for linger_seconds once it did; first signal[0] (an int64
    array, or empty for none) is incremented, with the GIL released too (kernels/spin.py). Without
    the JIT, no polling (a Python loop would hold the GIL): the counter is looked at once."""
    global _polls_per_second
    from numba import config

    if config.DISABLE_JIT:
        if signal.shape[0]:
            signal[0] += 1
        return counter[index] != seen
    from .kernels.spin import spin_until_changed

    if _polls_per_second is None:  # a poll's length depends on the CPU (PAUSE: 10-140 cycles)
        probe = np.zeros(1, np.int64)
        spin_until_changed(probe, 0, 0, 1, 0, _NO_SIGNAL, 0)  # compiled or loaded before timing
        fastest = float("inf")
        for _ in range(3):  # the fastest of three: a pause of the thread only makes one slower
            t0 = time.perf_counter()
            spin_until_changed(probe, 0, 0, 2000, 0, _NO_SIGNAL, 0)
            fastest = min(fastest, time.perf_counter() - t0)
        _polls_per_second = 2000 / max(fastest, 1e-6)
    return spin_until_changed(counter, index, seen, int(seconds * _polls_per_second),
                              int(linger_seconds * _polls_per_second), signal, 0)


def _forget_pools_after_fork():
    # A forked child (multiprocessing's default on Linux: the batch executor) inherits the pools
    # but not their threads; submitting to them would wait forever.
    _pools.clear()


if hasattr(os, "register_at_fork"):  # POSIX; Windows has no fork
    os.register_at_fork(after_in_child=_forget_pools_after_fork)


class PartQueue:
    """Items 0 .. n - 1, each handed out once, in order, to whichever thread asks first."""

    def __init__(self, n):
        self.n = n
        self._next = 0
        self._lock = threading.Lock()

    def take(self):
        """The next item not yet taken, or -1 when every one is."""
        with self._lock:
            item = self._next
            if item >= self.n:
                return -1
            self._next = item + 1
            return item


class _Run:
    """One run_parts call's parts, shared by the threads doing them: which part is next, how many are
    running, the first error. Once a part fails, no more are handed out."""

    def __init__(self, kernel, n_parts, args):
        self.kernel, self.n_parts, self.args = kernel, n_parts, args
        self._next = 0
        self._running = 0
        self.error = None
        self._changed = threading.Condition(threading.Lock())
        self._idle = np.zeros(1, np.int64)  # counts the times no part was running any more

    def do_parts(self, signal_later=False):
        """Take the next part and run it, until none is left (or one has failed). With signal_later
        (a pool thread), the count that wait() polls is not incremented here, with the GIL held, but
        returned, for the pool thread to increment once it has released the GIL (_Crew)."""
        owed = None
        while True:
            with self._changed:
                if self._next >= self.n_parts or self.error is not None:
                    return owed
                part = self._next
                self._next = part + 1
                self._running += 1
            error = None
            try:
                self.kernel(part, self.n_parts, *self.args)
            except BaseException as exc:  # raised again in the calling thread (wait)
                error = exc
            with self._changed:
                self._running -= 1
                if error is not None and self.error is None:
                    self.error = error
                if self._running == 0:
                    if signal_later:
                        owed = self._idle
                    else:
                        self._idle[0] += 1
                    self._changed.notify_all()
            if error is not None:
                return owed

    def wait(self):
        """Return when every part taken is done and no part is left to take; raise the first error.
        A pool thread that has not taken a part by then is not waited for (it will find none). Polls
        for the last parts for POLL_SECONDS before blocking."""
        polled = False
        while True:
            with self._changed:
                if not self._running and (self._next >= self.n_parts or self.error is not None):
                    break
                if polled:
                    self._changed.wait()
                    continue
                seen = int(self._idle[0])
            polled = not poll_until_changed(self._idle, 0, seen, POLL_SECONDS)
        # A pool thread that comes to this run late finds every part taken without looking at these:
        # let the frame's arrays go now (scratch.py reuses an output buffer once nothing holds it).
        self.kernel = self.args = None
        if self.error is not None:
            raise self.error


def run_parts(kernel, n_parts: int, *args) -> None:
    """Call kernel(part, n_parts, *args) for part in range(n_parts), on current_threads() threads.

    The calling thread and min(threads, n_parts) - 1 pool threads each take the next part not yet
    taken until none is left, so a part may run on any of them, and the call returns once every part
    is done, without waiting for a pool thread that has taken none: a pool thread that starts late
    does fewer parts, or none, instead of holding the stage up. A pool thread asleep for a frame's
    length took 0.15-0.45 ms here to start (medians of 200 hand-offs; 0.26-1.1 ms at the 90th
    percentile), as long as a 4K frame's whole projection; with parts fixed per thread in advance
    the calling thread waited that long after its own. The calling thread does every part when the
    pool's threads cannot be started (interpreter shutdown). An exception in a part is raised here;
    once one is raised, no further part starts, and the parts already running are waited for.
    """
    n_threads = min(current_threads(), n_parts)
    if n_threads <= 1:
        for part in range(n_parts):
            kernel(part, n_parts, *args)
        return
    run = _Run(kernel, n_parts, args)
    try:
        pool = _pool(n_threads - 1)
        for _ in range(1, n_threads):
            pool.submit(functools.partial(run.do_parts, True))
    except RuntimeError:
        # No new thread starts once the interpreter shuts down, while a daemon thread (the
        # explorer's server) may still be rendering: the calling thread takes the parts left.
        pass
    run.do_parts()
    run.wait()
