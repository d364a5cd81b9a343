"""kernels/bands.py: the binning of the draw list, and Phong frames drawn and lit band by band.

A Phong frame must come out the same bits whatever the bands (one, or dozens of band-sized
G-buffers) and the threads, and its lighting (shade.phong_rows, through the SIMD
lighting.illuminate_columns) must be illuminate() with surface_normal() at every pixel.
"""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from polyshade import Mesh, load_scene
from polyshade.kernels import bands
from polyshade.kernels.lighting import COLUMNS, W_ROWS, illuminate, material_color, pack_lighting
from polyshade.kernels.shade import phong_rows, surface_normal
from polyshade.pipeline import render_frame
from polyshade.primitives import icosphere


@settings(max_examples=60, deadline=None)
@given(height=st.integers(1, 80), n_bands=st.integers(1, 80), threads=st.sampled_from([1, 2, 3]), data=st.data())
def test_bins_hold_the_triangles_reaching_each_band_in_draw_order(height, n_bands, threads, data):
    from polyshade import workers

    n_bands = min(n_bands, height)
    n_tris = data.draw(st.integers(0, 40))
    rows = np.array([sorted(data.draw(st.tuples(st.integers(0, height), st.integers(0, height))))
                     for _ in range(n_tris)], np.int32).reshape(-1, 2)
    if n_tris and data.draw(st.booleans()):
        rows[0] = (rows[0, 1], rows[0, 1])   # a triangle with no rows reaches no band
    min_part, bands.MIN_TRIANGLES_PER_BIN_PART = bands.MIN_TRIANGLES_PER_BIN_PART, 1  # parts of any size
    try:
        with workers.threads(threads):
            bin_start, bin_tris = bands.bin_triangles(rows, height, n_bands)
    finally:
        bands.MIN_TRIANGLES_PER_BIN_PART = min_part
    assert bin_start[0] == 0 and bin_start[n_bands] == bin_tris.shape[0]
    for b in range(n_bands):
        lo, hi = b * height // n_bands, (b + 1) * height // n_bands
        expected = [t for t in range(n_tris) if rows[t, 0] < rows[t, 1] and rows[t, 0] < hi and rows[t, 1] > lo]
        assert bin_tris[bin_start[b]:bin_start[b + 1]].tolist() == expected


def _sphere_scene(**keys):
    base = {"mode": "phong", "width": 200, "height": 150, "camera": {"eye": [0, 0, 3]}}
    base.update(keys)
    return load_scene(base)


SCENES = {
    "default": {},
    "inside, back faces lit": {"cull": "none", "camera": {"eye": [0.1, 0.2, 0.3], "near": 0.01}},
    "point lights, blinn": {"reflection": "blinn", "lights": [
        {"type": "point", "position": [1, 2, 2], "color": [0.9, 0.7, 0.4], "attenuation": [1, 0.1, 0.05]},
        {"type": "directional", "direction": [-1, 0, 1], "color": [0.3, 0.2, 0.5]}]},
    "shininess 7.5, vertex colours": {"vertex_colors": True, "material": {
        "color": [0.9, 0.5, 0.2], "ka": 0.2, "kd": 0.7, "ks": 0.5, "shininess": 7.5}},
}


@pytest.fixture(scope="module")
def sphere():
    vertices, triangles = icosphere(3)
    colors = np.abs(vertices) / np.abs(vertices).max()
    return Mesh.from_arrays(vertices, triangles, vertex_colors=colors)


@pytest.mark.parametrize("name", sorted(SCENES))
def test_phong_frames_are_the_same_bits_for_any_bands_and_threads(sphere, name, monkeypatch):
    scene = _sphere_scene(**SCENES[name])
    monkeypatch.setattr(bands, "BAND_BYTES", 1 << 40)   # one band: the whole frame's G-buffer
    whole = render_frame(sphere, scene, threads=1, aovs=("normal",))
    whole_8bit = render_frame(sphere, scene, threads=1, output="uint8")
    assert whole.stats["raster_bands"] == 1 and whole.coverage.any()
    for band_bytes, threads in ((200 * 60 * 7, 1), (200 * 60 * 7, 2), (1, 2)):   # bands of 5-7 rows, of 1 row
        monkeypatch.setattr(bands, "BAND_BYTES", band_bytes)
        banded = render_frame(sphere, scene, threads=threads, aovs=("normal",))
        assert banded.stats["raster_bands"] == 150 if band_bytes == 1 else banded.stats["raster_bands"] >= 15
        for got, expected in ((banded.intensity, whole.intensity), (banded.normal, whole.normal),
                              (banded.depth, whole.depth), (banded.coverage, whole.coverage)):
            assert np.array_equal(got, expected)
        banded_8bit = render_frame(sphere, scene, threads=threads, output="uint8")
        assert np.array_equal(banded_8bit.image, whole_8bit.image)
        assert banded.stats["samples_written"] == whole.stats["samples_written"]


def test_phong_rows_is_illuminate_with_surface_normal_at_every_pixel():
    """A G-buffer of random channels, holes, back faces and too-short normals, lit by phong_rows and
    pixel by pixel by the scalar functions."""
    from types import SimpleNamespace

    rng = np.random.default_rng(8)
    height, width, n_faces = 5, 3 * COLUMNS + 17, 40
    scene = SimpleNamespace(
        material=SimpleNamespace(color=(0.9, 0.5, 0.2), ka=0.2, kd=0.7, ks=0.5, shininess=32.0),
        ambient=(1.0, 1.0, 1.0), reflection="phong",
        lights=[SimpleNamespace(type="point", position=(1.0, 2.0, 2.0), color=(0.9, 0.7, 0.4),
                                attenuation=(1.0, 0.1, 0.05), direction=None),
                SimpleNamespace(type="directional", direction=(0.3, 0.5, 0.8), color=(1.0, 1.0, 1.0),
                                position=None, attenuation=None)])
    material, lights = pack_lighting(scene, np.array([0.0, 0.0, 3.0]))
    tri_id = rng.integers(-1, n_faces, size=(height, width)).astype(np.int32)
    tri_id[:, 100:400] = 7                   # runs longer than COLUMNS, cut into pieces
    tri_id[2, :] = -1                        # an empty row
    gbuf = rng.normal(size=(height, 9, width))
    gbuf[0, 0:3, ::5] *= 1e-8                # normals too short to normalise: the face normal
    gbuf[1, 0:3, ::7] = 0.0
    gbuf[:, 6:9] = np.abs(gbuf[:, 6:9])      # vertex colours
    draw_face = rng.integers(0, 10, size=n_faces).astype(np.int32)
    draw_facing = np.where(rng.uniform(size=n_faces) < 0.3, -1, 1).astype(np.int8)
    face_normals = rng.normal(size=(10, 3))
    face_normals /= np.linalg.norm(face_normals, axis=1, keepdims=True)
    background = np.array([0.1, 0.2, 0.3])
    colors = material_color(material)
    for color_at in (6, -1):
        out = np.full((height, width, 3), np.nan)
        normal_out = np.full((height, width, 3), np.nan)
        image = np.zeros((1, 1, 3), np.uint8)
        phong_rows(0, height, tri_id, gbuf, 0, 0, 3, color_at, colors, draw_face, draw_facing, face_normals,
                   material, lights, background, False, out, image, True, normal_out, np.empty(W_ROWS * COLUMNS))
        for row in range(height):
            for i in range(width):
                t = tri_id[row, i]
                if t < 0:
                    assert np.array_equal(out[row, i], background) and not normal_out[row, i].any()
                    continue
                n = surface_normal(gbuf, row, i, 0, t, draw_face, draw_facing, face_normals)
                c = gbuf[row, 6:9, i] if color_at >= 0 else colors[0]
                expected = illuminate(*gbuf[row, 3:6, i], *n, *c, material, lights)
                assert np.array_equal(out[row, i], expected) and np.array_equal(normal_out[row, i], n), (row, i)


def test_a_part_held_up_leaves_its_bands_to_the_others(sphere, monkeypatch, every_part_split):
    """Bands go to whichever part is free: with the calling thread's part slowed down, the pool's
    part draws most of them, and the frame is the same bits as on one thread."""
    import threading
    import time

    scene = _sphere_scene()
    expected = render_frame(sphere, scene, threads=1, output="uint8")
    caller = threading.get_ident()
    drawn_by = {}
    raster_rows = bands.raster_rows
    longest_elsewhere = [0.0]

    def slow_on_the_caller(row_lo, *args):
        # The caller's part waits ten times as long as the other part's slowest band so far (at
        # least 20 ms): a band in pure Python (NUMBA_DISABLE_JIT=1) takes tens of milliseconds on
        # a busy machine, and a fixed wait would then no longer hold the caller back.
        drawn_by.setdefault(row_lo, []).append(threading.get_ident())
        if threading.get_ident() == caller:
            time.sleep(max(0.02, 10 * longest_elsewhere[0]))
            return raster_rows(row_lo, *args)
        started = time.perf_counter()
        result = raster_rows(row_lo, *args)
        longest_elsewhere[0] = max(longest_elsewhere[0], time.perf_counter() - started)
        return result

    monkeypatch.setattr(bands, "BAND_BYTES", 200 * 60 * 7)   # bands of 5-7 rows
    monkeypatch.setattr(bands, "raster_rows", slow_on_the_caller)
    frame = render_frame(sphere, scene, threads=2, output="uint8")
    n_bands = frame.stats["raster_bands"]
    assert n_bands >= 15 and frame.stats["raster_parts"] == 2
    assert len(drawn_by) == n_bands and all(len(threads) == 1 for threads in drawn_by.values())
    by_caller = sum(threads == [caller] for threads in drawn_by.values())
    assert by_caller <= n_bands // 4, f"the slowed part drew {by_caller} of {n_bands} bands"
    assert np.array_equal(frame.image, expected.image)


def test_work_balanced_bounds_split_the_work_evenly():
    # 64 bins of 17 rows, all the work in the lower quarter: the two bands meet inside it.
    work = np.zeros(64)
    work[48:] = 1.0
    bounds = bands.work_balanced_bounds(work, 17, 1080, 2)
    assert bounds[0] == 0 and bounds[-1] == 1080
    assert bounds[1] == 56 * 17
    assert np.array_equal(bands.work_balanced_bounds(np.zeros(64), 17, 1080, 3), bands.uniform_bounds(1080, 3))
    assert np.array_equal(bands.work_balanced_bounds(work, 17, 1080, 1), [0, 1080])


@settings(max_examples=60, deadline=None)
@given(work=st.lists(st.floats(0, 1e6), min_size=1, max_size=64), height=st.integers(1, 4000),
       n_bands=st.integers(1, 8))
def test_work_balanced_bounds_are_bands_of_the_image(work, height, n_bands):
    work = np.array(work)
    rows_per_bin = -(-height // work.size)
    edges = np.minimum(np.arange(work.size + 1) * rows_per_bin, height)
    work[np.diff(edges) == 0] = 0.0  # bins past the last row get no faces
    bounds = bands.work_balanced_bounds(work, rows_per_bin, height, n_bands)
    assert bounds.shape == (n_bands + 1,) and bounds[0] == 0 and bounds[-1] == height
    assert (np.diff(bounds) >= 0).all()
    if work.sum() > 0:
        # Each band holds about its share of the work, to within the one bin its bound falls in.
        row_work = np.repeat(work / np.maximum(np.diff(edges), 1), np.diff(edges))
        for b in range(n_bands):
            got = row_work[bounds[b]:bounds[b + 1]].sum()
            assert abs(got - work.sum() / n_bands) <= work.max() + 1e-6 * work.sum()


def test_two_threads_split_an_off_centre_mesh_by_its_work(monkeypatch):
    """A sphere in the lower part of the image: the two bands meet below the middle, each covers
    about half its pixels, and the image is the one-thread image."""
    vertices, triangles = icosphere(5)
    mesh = Mesh.from_arrays(vertices * 0.5 + [0.0, -0.55, 0.0], triangles)
    scene = load_scene({"mode": "gouraud", "width": 400, "height": 300,
                        "camera": {"eye": [0, 0, 3], "target": [0, 0, 0]}})
    seen = []
    balanced = bands.work_balanced_bounds
    monkeypatch.setattr(bands, "work_balanced_bounds", lambda *args: seen.append(balanced(*args)) or seen[-1])
    monkeypatch.setattr("polyshade.pipeline.MIN_RASTER_WORK_PER_BAND", 1)
    two = render_frame(mesh, scene, threads=2, output="uint8")
    one = render_frame(mesh, scene, threads=1, output="uint8")
    assert np.array_equal(two.image, one.image) and two.stats["raster_bands"] == 2
    (bounds,) = seen
    covered = [int(two.coverage[bounds[b]:bounds[b + 1]].sum()) for b in range(2)]
    halves = int(two.coverage[:150].sum()), int(two.coverage[150:].sum())
    assert bounds[1] > 170 and max(halves) > 3 * min(halves)
    assert max(covered) < 1.25 * min(covered), (bounds, covered)


def test_the_direct_framebuffer_must_be_contiguous():
    # The edge walker writes the framebuffer's rows flat, through a reshaped view; a strided array
    # would be reshaped into a copy and the frame written to nowhere, so it is refused.
    framebuffer = np.zeros((8, 16, 3), np.uint8)[:, ::2]
    with pytest.raises(ValueError, match="C-contiguous"):
        bands.rasterize(np.zeros((3, 4)), np.zeros((3, 2), np.int64), np.zeros((0, 4)), np.zeros((0, 2), np.int64),
                        np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                        np.zeros((1, 3), np.int32), np.ones(1, np.int8), np.zeros((1, 2), np.int32), True, False, 1,
                        np.zeros((8, 8)), np.zeros((8, 8), np.int32), np.zeros((8, 0, 8)), np.zeros((1, 3), np.int64),
                        framebuffer, np.zeros(3))
