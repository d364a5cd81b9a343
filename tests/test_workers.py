"""polyshade.workers: parts spread over threads, the per-thread thread count, errors."""
import os
import threading
import time

import numpy as np
import pytest

from polyshade import workers


def _record(part, n_parts, seen, lock):
    with lock:
        seen.append((part, n_parts, threading.get_ident()))


@pytest.mark.parametrize("n_threads,n_parts", [(1, 5), (2, 2), (2, 7), (3, 16), (4, 3)])
def test_every_part_runs_once_on_at_most_n_threads(n_threads, n_parts):
    seen, lock = [], threading.Lock()
    with workers.threads(n_threads):
        workers.run_parts(_record, n_parts, seen, lock)
    assert sorted(p for p, _, _ in seen) == list(range(n_parts))
    assert all(n == n_parts for _, n, _ in seen)
    threads_used = {ident for _, _, ident in seen}
    assert len(threads_used) <= min(n_threads, n_parts)
    if n_threads == 1:
        assert threads_used == {threading.get_ident()}


def _busy_pool_thread(n_workers=1):
    """Keep the pool thread of a 2-thread run busy until the returned event is set; (event, a list
    that gets True once the blocking job has finished)."""
    release, finished = threading.Event(), []

    def block():
        release.wait(timeout=20)
        finished.append(True)

    workers._pool(n_workers).submit(block)
    return release, finished


def _drain(n_workers=1):
    # Returns once the pool thread has done every job posted to it before.
    done = threading.Event()
    workers._pool(n_workers).submit(done.set)
    assert done.wait(timeout=20)


def test_a_pool_thread_that_starts_late_is_not_waited_for():
    # A pool thread that has taken no part when the calling thread has done them all (here: one busy
    # with an earlier job; in a frame: one still waking up) holds nothing up and runs nothing later.
    seen, lock = [], threading.Lock()
    release, finished = _busy_pool_thread()
    try:
        with workers.threads(2):
            workers.run_parts(_record, 4, seen, lock)
        assert not finished  # returned while the pool thread was still busy
        assert [(p, ident) for p, _, ident in seen] == [(p, threading.get_ident()) for p in range(4)]
    finally:
        release.set()
    _drain()
    assert sorted(p for p, _, _ in seen) == [0, 1, 2, 3]  # the late thread found no part left


def test_no_part_starts_after_a_part_has_failed():
    ran = []

    def fail_first(part, n_parts):
        ran.append(part)
        if part == 0:
            raise ValueError("part 0 failed")

    release, _ = _busy_pool_thread()
    try:
        with workers.threads(2), pytest.raises(ValueError, match="part 0 failed"):
            workers.run_parts(fail_first, 10)
    finally:
        release.set()
    _drain()
    assert ran == [0]


def test_a_pool_thread_does_the_jobs_posted_to_it_in_turn():
    order = []
    release, _ = _busy_pool_thread()
    for k in range(50):
        workers._pool(1).submit(lambda k=k: order.append(k))
    release.set()
    _drain()
    assert order == list(range(50))


def test_parts_wait_for_a_pool_thread_that_has_taken_one():
    # The calling thread's wait (polled, then blocking) returns only once the pool thread's part is done.
    started, finish, done = threading.Event(), threading.Event(), []

    def parts(part, n_parts):
        if threading.current_thread() is threading.main_thread():
            assert started.wait(timeout=20)  # the pool thread has taken the other part
            finish.set()
        else:
            started.set()
            assert finish.wait(timeout=20)
            time.sleep(0.05)  # longer than the polling: the calling thread blocks, and is woken
            done.append(part)

    with workers.threads(2):
        workers.run_parts(parts, 2)
    assert len(done) == 1


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1",
                    reason="without the JIT nothing polls: poll_until_changed looks at the counter once")
def test_polling_sees_another_threads_store_and_gives_up_when_there_is_none():
    counter = np.zeros(16, np.int64)
    t0 = time.perf_counter()
    assert not workers.poll_until_changed(counter, 8, 0, 0.01)
    assert 0.002 < time.perf_counter() - t0 < 5.0  # it polled, about as long as asked, then gave up
    assert workers.poll_until_changed(counter, 8, 5, 0.01)  # already different: at once

    def store():
        time.sleep(0.02)
        counter[8] = 7

    writer = threading.Thread(target=store)
    writer.start()
    assert workers.poll_until_changed(counter, 8, 0, 10.0)
    writer.join()
    assert counter[8] == 7


def test_part_queue_hands_out_every_item_once_across_threads():
    queue = workers.PartQueue(5000)
    taken = [[] for _ in range(4)]

    def take_all(into):
        for item in iter(queue.take, -1):
            into.append(item)

    threads = [threading.Thread(target=take_all, args=(into,)) for into in taken]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(b for into in taken for b in into) == list(range(5000))
    assert all(into == sorted(into) for into in taken)  # each thread takes them in order
    assert queue.take() == -1


def test_parts_really_run_at_the_same_time():
    # Two parts that each wait for the other: only finishes if they run concurrently.
    barrier = threading.Barrier(2, timeout=10)

    def meet(part, n_parts):
        barrier.wait()

    with workers.threads(2):
        workers.run_parts(meet, 2)


def test_an_error_in_a_part_is_raised_to_the_caller():
    def fail_in_part_1(part, n_parts):
        if part == 1:
            raise ValueError("part 1 failed")

    with workers.threads(2), pytest.raises(ValueError, match="part 1 failed"):
        workers.run_parts(fail_in_part_1, 4)


def test_thread_count_is_per_calling_thread_and_restored():
    default = workers.current_threads()
    assert default == workers.available_threads()
    inside = {}
    with workers.threads(3):
        assert workers.current_threads() == 3
        other = threading.Thread(target=lambda: inside.setdefault("n", workers.current_threads()))
        other.start()
        other.join()
        with workers.threads(None):
            assert workers.current_threads() == default
        assert workers.current_threads() == 3
    assert inside["n"] == default  # another thread keeps its own setting
    assert workers.current_threads() == default


def test_kernel_results_do_not_depend_on_the_thread_count(every_part_split):
    from polyshade.kernels.lighting import EVERY_POINT, illuminate_points, material_color, pack_lighting
    from polyshade.scene import Scene

    rng = np.random.default_rng(5)
    positions = rng.normal(size=(1001, 3))
    normals = rng.normal(size=(1001, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    material, lights = pack_lighting(Scene(), np.array([0.0, 0.0, 3.0]))
    outs = []
    for n in (1, 2, 3):
        out = np.zeros((1001, 3))
        with workers.threads(n):
            illuminate_points(positions, normals, material_color(material), False, material, lights, True,
                              EVERY_POINT, out)
        outs.append(out)
    assert outs[0].any()
    for other in outs[1:]:
        assert np.array_equal(outs[0], other)


def test_parts_run_in_the_calling_thread_when_no_pool_thread_can_start(monkeypatch):
    # At interpreter shutdown Thread.start raises RuntimeError, while a daemon thread (the
    # explorer's server) may still be rendering.
    def no_new_threads(self, *args, **kwargs):
        raise RuntimeError("can't create new thread at interpreter shutdown")

    monkeypatch.setattr(workers, "_pools", {})
    monkeypatch.setattr(threading.Thread, "start", no_new_threads)
    seen, lock = [], threading.Lock()
    with workers.threads(3):
        workers.run_parts(_record, 5, seen, lock)
    assert sorted(p for p, _, _ in seen) == list(range(5))
    assert {ident for _, _, ident in seen} == {threading.get_ident()}


@pytest.mark.parametrize("n_items,min_items,threads,expected", [
    (0, 100, 2, 1), (99, 100, 2, 1), (250, 100, 2, 2), (10**6, 100, 2, 2), (10**6, 100, 4, 4), (350, 100, 8, 3)])
def test_parts_for_never_makes_parts_smaller_than_asked(n_items, min_items, threads, expected):
    with workers.threads(threads):
        assert workers.parts_for(n_items, min_items) == expected


def test_small_frames_run_in_one_part_and_large_ones_use_every_thread():
    from polyshade import Mesh, load_scene
    from polyshade.pipeline import render_frame
    from polyshade.primitives import icosphere

    sphere = Mesh.from_arrays(*icosphere(1))
    small = render_frame(sphere, load_scene({"width": 64, "height": 48, "camera": {"eye": [0, 0, 3]}}), threads=2)
    large = render_frame(sphere, load_scene({"width": 1024, "height": 768, "camera": {"eye": [0, 0, 3]}}), threads=2)
    assert small.stats["raster_parts"] == 1 and large.stats["raster_parts"] == 2
    assert np.array_equal(large.coverage, render_frame(
        sphere, load_scene({"width": 1024, "height": 768, "camera": {"eye": [0, 0, 3]}}), threads=1).coverage)


def _render_parts_in_child(queue):
    seen, lock = [], threading.Lock()
    with workers.threads(2):
        workers.run_parts(_record, 4, seen, lock)
    queue.put(sorted(p for p, _, _ in seen))


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_gets_fresh_pools():
    import multiprocessing

    with workers.threads(2):  # the parent's pool exists, with a live thread
        workers.run_parts(_record, 2, [], threading.Lock())
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_render_parts_in_child, args=(queue,), daemon=True)
    child.start()
    child.join(timeout=30)
    if child.is_alive():
        child.kill()
        pytest.fail("the forked child hung: it submitted to the parent's pool, whose threads it does not have")
    assert child.exitcode == 0
    assert queue.get(timeout=5) == [0, 1, 2, 3]


def _thread_state(native_id):
    with open(f"/proc/self/task/{native_id}/stat") as stat:
        return stat.read().rsplit(")", 1)[1].split()[0]


@pytest.mark.skipif(not os.path.exists("/proc/self/task"), reason="reads thread states from Linux's /proc")
@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="without the JIT nothing polls")
def test_rest_stops_the_pool_threads_polling_and_they_still_take_parts_after(monkeypatch):
    monkeypatch.setattr(workers, "POLL_SECONDS", 30.0)  # polls all through the test unless told to rest
    seen, lock = [], threading.Lock()
    with workers.threads(2):
        workers.run_parts(_record, 2, seen, lock)
    pool_thread = workers._pool(1).threads[0]  # (each thread count's pool names its threads alike)
    workers._pool(1).submit(lambda: None)  # a job it polls for after, if it was asleep
    time.sleep(0.05)
    assert _thread_state(pool_thread.native_id) == "R"  # polling, a core's worth
    workers.rest()
    deadline = time.perf_counter() + 5.0
    while _thread_state(pool_thread.native_id) != "S" and time.perf_counter() < deadline:
        time.sleep(0.0005)
    time.sleep(0.01)  # longer than the linger after the signal: a thread still polling would run
    assert _thread_state(pool_thread.native_id) == "S"
    barrier, finished = threading.Barrier(2, timeout=20), []

    def both(part, n_parts):  # returns only if both threads take a part
        finished.append(part)
        barrier.wait()

    with workers.threads(2):
        workers.run_parts(both, 2)
    assert sorted(finished) == [0, 1]
    workers.rest()
