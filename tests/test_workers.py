"""polyshade.workers: parts spread over threads, the per-thread thread count, errors."""
import os
import threading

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
    # The calling thread does part 0 (and every n_threads-th after it) itself.
    caller = threading.get_ident()
    assert {p for p, _, ident in seen if ident == caller} == set(range(0, n_parts, min(n_threads, n_parts)))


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


def test_parts_the_pool_refuses_run_in_the_calling_thread(monkeypatch):
    # At interpreter shutdown ThreadPoolExecutor.submit raises RuntimeError, while a daemon thread
    # (the explorer's server) may still be rendering.
    class ClosedPool:
        def submit(self, *args, **kwargs):
            raise RuntimeError("cannot schedule new futures after interpreter shutdown")

    monkeypatch.setattr(workers, "_pool", lambda n: ClosedPool())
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
