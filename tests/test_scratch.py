"""polyshade.scratch: the work arrays render_frame keeps between frames, and that keeping them
changes no bit of any frame."""
import threading

import numpy as np
import pytest

from polyshade import scratch
from polyshade.mesh import Mesh
from polyshade.pipeline import render_frame
from polyshade.primitives import icosphere, torus
from polyshade.scene import load_scene


@pytest.fixture(autouse=True)
def empty_pool():
    scratch.release()
    yield
    scratch.release()


def test_take_gives_the_shape_and_dtype_asked_for():
    a = scratch.take("a", (5, 3), np.int32)
    assert a.shape == (5, 3) and a.dtype == np.int32 and a.flags.c_contiguous and a.flags.writeable
    assert scratch.take("b", 7).shape == (7,) and scratch.take("b", 7).dtype == np.float64
    assert scratch.take("empty", (0, 4)).shape == (0, 4)


def test_the_same_name_reuses_its_memory_and_other_names_do_not_share_it():
    a = scratch.take("a", (100, 4))
    a[:] = 7.0
    again = scratch.take("a", (100, 4))
    assert np.shares_memory(a, again) and (again == 7.0).all()  # contents are whatever was left
    smaller = scratch.take("a", (60, 4))
    assert np.shares_memory(a, smaller)
    b = scratch.take("b", (100, 4))
    assert not np.shares_memory(a, b)


def test_a_buffer_grows_with_slack_and_shrinks_when_far_too_big():
    first = scratch.take("a", 10_000)
    room = 10_000 + int(10_000 * scratch.GROWTH)
    assert np.shares_memory(first, scratch.take("a", room))  # the slack serves a slightly larger frame
    bigger = scratch.take("a", room + 1)  # beyond the buffer: a new one
    assert not np.shares_memory(first, bigger)
    much_smaller = scratch.take("a", 100)  # SHRINK_FACTOR x 100 + SMALL is below its size: reallocated
    assert not np.shares_memory(bigger, much_smaller)
    assert scratch.held_bytes() < 1000 * 8


def test_another_dtype_reallocates():
    a = scratch.take("a", 64, np.float64)
    b = scratch.take("a", 64, np.int64)
    assert b.dtype == np.int64 and not np.shares_memory(a, b)


def test_ranges_hold_their_numbers_at_every_size():
    for n in (0, 5, 1000, 1001, 3, 5000):
        assert np.array_equal(scratch.take_range("r", n), np.arange(n, dtype=np.int32))
    assert scratch.take_range("r", 5000).dtype == np.int32


def test_each_thread_has_its_own_buffers():
    mine = scratch.take("a", 1000)
    theirs = []
    thread = threading.Thread(target=lambda: theirs.append(scratch.take("a", 1000)))
    thread.start()
    thread.join()
    assert not np.shares_memory(mine, theirs[0])
    assert np.shares_memory(mine, scratch.take("a", 1000))


def test_release_drops_every_buffer():
    scratch.take("a", 1000)
    scratch.take_range("r", 1000)
    assert scratch.held_bytes() >= 1000 * 8 + 1000 * 4
    scratch.release()
    assert scratch.held_bytes() == 0


# --------------------------------------------------------------------------------------------------
# render_frame with its buffers kept


def _poison_every_buffer(seed):
    """Fill every kept work array with random bytes (NaNs, huge ints, negative ids): a frame that
    read anything a previous frame left would change."""
    rng = np.random.default_rng(seed)
    arrays, _ranges = scratch._pools()  # the ranges' contents are part of their contract: not poisoned
    assert arrays
    for buffer in arrays.values():
        raw = buffer.view(np.uint8)
        raw[:] = rng.integers(0, 256, raw.size, dtype=np.uint8)


def _sphere_on_a_floor():
    """An open mesh (drawn two-sided) whose floor reaches behind the eye: near-plane clipping."""
    vertices, triangles = icosphere(3)
    floor = np.array([[-20.0, -1.2, -20.0], [20.0, -1.2, -20.0], [20.0, -1.2, 20.0], [-20.0, -1.2, 20.0]])
    floor_triangles = np.array([[0, 2, 1], [0, 3, 2]]) + len(vertices)
    return Mesh.from_arrays(np.vstack([vertices, floor]), np.vstack([triangles, floor_triangles]))


SPHERE = Mesh.from_arrays(*icosphere(3))
FLOOR = _sphere_on_a_floor()
TORUS = Mesh.from_arrays(*torus(1.0, 0.4, 24, 12))
ON_THE_FLOOR = {"camera": {"eye": [0.0, 0.2, 3.0], "target": [0.0, 0.0, 0.0]}}
CASES = [
    ("none", SPHERE, {}),
    ("flat", SPHERE, {"cull": "none"}),
    ("gouraud", SPHERE, {}),
    ("gouraud", FLOOR, ON_THE_FLOOR),
    ("phong", SPHERE, {"lights": [{"type": "point", "position": [1.0, 2.0, 3.0]}]}),
    ("phong", FLOOR, {**ON_THE_FLOOR, "material": {"shininess": 7.5}}),
]


@pytest.mark.parametrize("output", ["float", "uint8"])
@pytest.mark.parametrize("mode, mesh, keys", CASES, ids=[f"{m}-{i}" for i, (m, _, _) in enumerate(CASES)])
def test_a_frame_does_not_depend_on_what_earlier_frames_left_in_the_buffers(mode, mesh, keys, output):
    scene = load_scene({"mode": mode, "width": 67, "height": 45, **keys})
    first = render_frame(mesh, scene, aovs=("normal",), output=output)
    # Another mesh, size and mode in between, then every buffer filled with garbage.
    render_frame(TORUS, load_scene({"mode": "phong", "width": 90, "height": 31, "cull": "none"}), output=output)
    _poison_every_buffer(len(keys))
    again = render_frame(mesh, scene, aovs=("normal",), output=output)
    for name in ("intensity", "image", "coverage", "depth", "normal"):
        a, b = getattr(first, name), getattr(again, name)
        assert (a is None) == (b is None)
        if a is not None:
            assert np.array_equal(a, b, equal_nan=True), name
    assert first.coverage.any()
    assert first.stats == {**again.stats, "seconds": first.stats["seconds"]}
    assert first.stats["clip_pieces"] > 0 if mesh is FLOOR else first.stats["clipped"] == 0


def test_a_frame_never_hands_out_a_kept_buffer():
    scene = load_scene({"mode": "gouraud", "width": 64, "height": 48})
    frames = [render_frame(SPHERE, scene, aovs=("normal",), output=output) for output in ("float", "uint8")]
    kept = [buffer for buffers in scratch._pools() for buffer in buffers.values()]
    assert kept
    for frame in frames:
        for name in ("intensity", "image", "coverage", "depth", "normal"):
            array = getattr(frame, name)
            if array is not None:
                assert not any(np.shares_memory(array, buffer) for buffer in kept), name
    # ... and the frame it returned earlier is not overwritten by the next one.
    before = frames[0].intensity.copy()
    render_frame(TORUS, load_scene({"mode": "gouraud", "width": 64, "height": 48}))
    assert np.array_equal(frames[0].intensity, before)
