"""Where jobs run. Every executor runs the same function, work.run_job, on the same plain-data jobs
(tuples of plan.Item), and yields (job, records) as jobs finish, in completion order.

- InlineExecutor: in this process, one job after the other (library use, debugging, tests).
- LocalExecutor: a ProcessPoolExecutor of N 'spawn' processes; each worker's initializer sets its
  Numba thread count (cores // N, so N workers do not oversubscribe the cores), makes it ignore
  Ctrl-C (the driver handles it) and die with the driver; its first render warms the JIT, once.
- DaskExecutor: a dask.distributed cluster (Client(address)); client.map(run_job, jobs). A worker
  plugin warms the JIT once per worker process, also on workers that join later.

Nothing but the jobs goes to workers (paths and scene dicts, a few hundred bytes an item) and nothing
but the records comes back: mesh and image bytes stay on the (shared) file system.
"""
from __future__ import annotations

import os
import re
from collections import deque

from ..errors import SceneError
from .plan import BatchError
from .work import failed_record, run_job, warm_up


def _failed(job, message):
    return [failed_record(item, message) for item in job]


class InlineExecutor:
    """Runs the jobs in the calling process, in order."""

    description = "inline (this process)"

    def __init__(self, threads=None):
        self.threads = threads

    def map_jobs(self, jobs, force=False):
        for job in jobs:
            yield job, run_job(job, force=force, threads=self.threads)


# --------------------------------------------------------------------------------------------------
# Local processes


def _init_worker(threads):
    """ProcessPoolExecutor initializer: once per worker process."""
    import signal
    import sys

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group: the driver decides
    if sys.platform.startswith("linux"):
        try:  # die with the driver (kill -9 of the driver would otherwise leave idle workers behind)
            import ctypes

            PR_SET_PDEATHSIG = 1
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
            if os.getppid() == 1:
                os._exit(1)
        except (OSError, AttributeError):
            pass
    from polyshade import workers

    workers.set_default_threads(min(int(threads), workers.available_threads()))
    # The JIT is warmed lazily, by the worker's first render (work.warm_up, once per process): a
    # resumed batch whose outputs are all current then never loads a kernel.


class LocalExecutor:
    """N worker processes on this machine (concurrent.futures.ProcessPoolExecutor, 'spawn' start).

    At most 2 * N jobs are in flight at once, so a batch of millions of items does not queue millions
    of futures. A worker that dies (out of memory, a crash in native code) fails the jobs that were in
    flight with a one-line error; the pool is started again for the rest.
    """

    def __init__(self, workers=None, threads_per_worker=None):
        cores = os.cpu_count() or 1
        self.workers = int(workers or cores)
        if self.workers < 1:
            raise SceneError(f"--workers must be at least 1, got {self.workers}")
        self.threads = int(threads_per_worker or max(1, cores // self.workers))
        self.description = f"local: {self.workers} worker process{'es' if self.workers > 1 else ''}, " \
                           f"{self.threads} thread{'s' if self.threads > 1 else ''} each"

    def _pool(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # spawn, not fork: Numba's OpenMP/TBB thread pools and the driver's threads do not survive fork.
        return ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_init_worker, initargs=(self.threads,))

    def map_jobs(self, jobs, force=False):
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        pending = deque(jobs)
        in_flight = {}
        pool = self._pool()
        clean_exit = False
        try:
            while pending or in_flight:
                while pending and len(in_flight) < 2 * self.workers:
                    job = pending.popleft()
                    try:
                        in_flight[pool.submit(run_job, job, force, self.threads)] = job
                    except BrokenProcessPool:
                        pending.appendleft(job)
                        break
                done, _ = wait(list(in_flight), return_when=FIRST_COMPLETED) if in_flight else (set(), None)
                broken = not in_flight
                for future in done:
                    job = in_flight.pop(future)
                    try:
                        records = future.result()
                    except BrokenProcessPool:
                        broken = True
                        records = _failed(job, "a worker process died while this mesh was in flight "
                                               "(out of memory, or killed); run the batch again to retry it")
                    except Exception as exc:  # an item that cannot be pickled, ...
                        records = _failed(job, f"worker error: {type(exc).__name__}: {exc}")
                    yield job, records
                if broken:
                    for future, job in list(in_flight.items()):
                        yield job, _failed(job, "a worker process died while this mesh was in flight "
                                                "(out of memory, or killed); run the batch again to retry it")
                    in_flight.clear()
                    pool.shutdown(wait=False, cancel_futures=True)
                    pool = self._pool()
            clean_exit = True
        finally:
            # Normal end: wait for the workers to exit. Ctrl-C or an error in the driver: cancel what
            # has not started and do not wait (workers finish their current item, atomically, and exit).
            pool.shutdown(wait=clean_exit, cancel_futures=True)


# --------------------------------------------------------------------------------------------------
# Dask


_ADDRESS = re.compile(r"^(?:(tcp|tls|ucx|ws|wss|inproc)://)?(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.\-]+)(?::(\d{1,5}))?$")


def check_scheduler_address(address):
    """SceneError (exit code 2) for an address that is not scheme://host:port or host:port."""
    match = _ADDRESS.match(address or "") if isinstance(address, str) else None
    if match is None or (match.group(1) != "inproc" and match.group(3) is None):
        raise SceneError(f"--scheduler must look like tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786), got {address!r}")
    return address


def _worker_version():
    import polyshade

    return polyshade.__version__


def _warm_up_plugin():
    from distributed.diagnostics.plugin import WorkerPlugin

    class PolyshadeWarmUp(WorkerPlugin):
        """Loads polyshade's compiled kernels once per worker process, when the worker starts or joins."""

        name = "polyshade-warm-up"

        def setup(self, worker):
            warm_up()

    return PolyshadeWarmUp()


class DaskExecutor:
    """Jobs on a dask.distributed cluster: Client(address), client.map(run_job, jobs).

    Every worker needs polyshade installed (the same version: checked on connect) and must see the mesh
    paths and the output folder at the same paths as the driver (a shared file system): workers read
    the meshes and write the images themselves, so no mesh or image bytes pass through the scheduler.
    Pass `client` to use a Client you made (it is not closed), or `address` to connect.
    """

    def __init__(self, address=None, client=None, timeout=10.0):
        self.address = address
        self.client = client
        self._owned = False
        self.timeout = timeout
        self.description = f"dask: {address or client.scheduler.address}"

    def connect(self):
        """Connect (when given an address) and check the workers; BatchError when that fails.
        Called by map_jobs when not called before."""
        if self.client is not None:
            return self.client
        try:
            from distributed import Client
        except ImportError:
            raise BatchError("--scheduler needs dask.distributed: pip install 'polyshade[distributed]'") from None
        check_scheduler_address(self.address)
        try:
            client = Client(self.address, timeout=self.timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            message = " ".join(str(exc).split())
            raise BatchError(f"cannot reach the Dask scheduler at {self.address}: {message}") from None
        self.client, self._owned = client, True
        try:
            self._check_workers(client)
        except BaseException:
            self.close()
            raise
        return client

    def close(self):
        """Close the Client if this executor made it."""
        if self._owned and self.client is not None:
            self.client.close()
            self.client, self._owned = None, False

    def map_jobs(self, jobs, force=False):
        from distributed import as_completed

        client = self.connect()
        jobs = list(jobs)
        try:
            client.register_plugin(_warm_up_plugin(), name="polyshade-warm-up")
        except Exception:  # an older distributed: the first render in each worker warms up lazily
            pass
        futures = client.map(run_job, jobs, force=force, pure=False)
        job_of = {future.key: job for future, job in zip(futures, jobs)}
        try:
            for future in as_completed(futures, loop=client.loop):
                job = job_of[future.key]
                try:
                    records = future.result()
                except Exception as exc:  # KilledWorker, a lost connection, ...
                    records = _failed(job, f"dask: {type(exc).__name__}: {' '.join(str(exc).split())[:200]}")
                future.release()
                yield job, records
        finally:
            client.cancel([f for f in futures if not f.done()])

    def _check_workers(self, client):
        from .. import __version__

        try:
            versions = client.run(_worker_version)
        except Exception as exc:
            raise BatchError(f"the Dask workers cannot run polyshade (is it installed on them?): "
                             f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}") from None
        if not versions:
            raise BatchError(f"the Dask cluster at {client.scheduler.address} has no workers")
        wrong = {address: v for address, v in versions.items() if v != __version__}
        if wrong:
            address, version = next(iter(wrong.items()))
            raise BatchError(f"Dask worker {address} has polyshade {version}, this is {__version__}; "
                             f"install the same version on every worker")
