"""polyshade.scratch: the work arrays render_frame keeps between frames, and that keeping them
changes no bit of any frame."""
import sys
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


def test_a_buffer_grows_with_slack_and_never_shrinks():
    first = scratch.take("a", 10_000)
    room = 10_000 + int(10_000 * scratch.GROWTH)
    assert np.shares_memory(first, scratch.take("a", room))  # the slack serves a slightly larger frame
    bigger = scratch.take("a", room + 1)  # beyond the buffer: a new one
    assert not np.shares_memory(first, bigger)
    # A small frame between big ones uses the big buffer: nothing is reallocated either way.
    assert np.shares_memory(bigger, scratch.take("a", 100))
    assert np.shares_memory(bigger, scratch.take("a", room + 1))
    assert scratch.held_bytes() == (room + 1 + int((room + 1) * scratch.GROWTH)) * 8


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


def _free_output_buffers():
    """The kept output buffers nothing references (what take_output may hand out next)."""
    return [ring[i] for ring in scratch._pools()[2].values() for i in range(len(ring))
            if sys.getrefcount(ring[i]) == 2]  # the ring's reference and the argument's: nothing else


def _poison_every_buffer(seed):
    """Fill every kept work array and every free output buffer with random bytes (NaNs, huge ints,
    negative ids): a frame that read anything a previous frame left would change."""
    rng = np.random.default_rng(seed)
    arrays = scratch._pools()[0]  # the ranges' contents are part of their contract: not poisoned
    outputs = _free_output_buffers()
    assert arrays and outputs
    for buffer in list(arrays.values()) + outputs:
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


OUTPUTS = ("intensity", "image", "coverage", "depth", "normal")


@pytest.mark.parametrize("output", ["float", "uint8"])
@pytest.mark.parametrize("mode, mesh, keys", CASES, ids=[f"{m}-{i}" for i, (m, _, _) in enumerate(CASES)])
def test_a_frame_does_not_depend_on_what_earlier_frames_left_in_the_buffers(mode, mesh, keys, output,
                                                                           every_part_split):
    scene = load_scene({"mode": mode, "width": 67, "height": 45, **keys})
    first = render_frame(mesh, scene, aovs=("normal",), output=output, threads=2)
    assert first.stats["raster_bands"] >= 2
    expected = {name: None if getattr(first, name) is None else getattr(first, name).copy() for name in OUTPUTS}
    stats = first.stats
    assert first.coverage.any()
    del first  # its arrays' buffers are free to be reused
    # Another mesh, size and mode in between, then every buffer filled with garbage.
    render_frame(TORUS, load_scene({"mode": "phong", "width": 90, "height": 31, "cull": "none"}), output=output)
    _poison_every_buffer(len(keys))
    again = render_frame(mesh, scene, aovs=("normal",), output=output, threads=2)
    for name in OUTPUTS:
        a, b = expected[name], getattr(again, name)
        assert (a is None) == (b is None)
        if a is not None:
            assert np.array_equal(a, b, equal_nan=True), name
    assert stats == {**again.stats, "seconds": stats["seconds"]}
    assert stats["clip_pieces"] > 0 if mesh is FLOOR else stats["clipped"] == 0
    # The poisoned buffers were the ones reused: the outputs are views of kept buffers (all but the
    # coverage, which the Frame makes from depth when it is first read).
    kept = [b for ring in scratch._pools()[2].values() for b in ring]
    assert all(any(np.shares_memory(getattr(again, name), b) for b in kept)
               for name in OUTPUTS if getattr(again, name) is not None and name != "coverage")


def test_a_frame_the_caller_keeps_is_never_written_to():
    scene = load_scene({"mode": "gouraud", "width": 64, "height": 48})
    other = load_scene({"mode": "phong", "width": 64, "height": 48})
    kept = [render_frame(SPHERE, scene, aovs=("normal",), output=output) for output in ("float", "uint8")]
    copies = [{name: getattr(f, name).copy() for name in OUTPUTS if getattr(f, name) is not None} for f in kept]
    view = render_frame(SPHERE, scene).depth[10:20]  # only a view of this frame's depth survives
    view_copy = view.copy()
    later = [render_frame(TORUS, other, aovs=("normal",), output=output) for output in ("float", "uint8", "float")]
    for frame, saved in zip(kept, copies):
        for name, values in saved.items():
            assert np.array_equal(getattr(frame, name), values), name
    assert np.array_equal(view, view_copy)
    # No two live frames share memory.
    live = [getattr(f, n) for f in kept + later for n in OUTPUTS if getattr(f, n) is not None] + [view]
    for i, a in enumerate(live):
        assert not any(np.shares_memory(a, b) for b in live[i + 1:])


def test_a_dropped_frame_s_memory_is_reused():
    scene = load_scene({"mode": "gouraud", "width": 64, "height": 48})
    first = render_frame(SPHERE, scene, output="uint8")
    address = first.image.__array_interface__["data"][0]
    del first
    assert render_frame(SPHERE, scene, output="uint8").image.__array_interface__["data"][0] == address
    held = render_frame(SPHERE, scene, output="uint8")  # kept while the next one renders
    following = render_frame(SPHERE, scene, output="uint8")
    assert not np.shares_memory(held.image, following.image)
    del held
    assert render_frame(SPHERE, scene, output="uint8").image.__array_interface__["data"][0] != \
        following.image.__array_interface__["data"][0]
