"""Stress: degenerate input. Zero-area, collinear, duplicate vertices and faces, slivers up to aspect
1e7, sub-pixel triangles, vertices exactly on pixel centres and on shared edges."""
import numpy as np
import pytest

from polyshade.primitives import icosphere
from rasterhelp import barycentric_at_centres, brute_force_coverage, raster
from stresshelp import MODES, assert_finite_frame, frame, image, measure, mesh

EYE = {"eye": [0.5, 0.5, 3.0], "target": [0.5, 0.5, 0.0]}


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("vertices", [
    [[0, 0, 0], [1, 1, 0], [2, 2, 0]],          # collinear
    [[0, 0, 0], [1, 0, 0], [1, 0, 0]],          # two equal vertices
    [[0.3, 0.3, 0]] * 3,                        # a point
    [[0, 0, 0], [1, 0, 1e-300], [2, 0, 0]],     # collinear up to an underflowing offset
], ids=["collinear", "repeated-vertex", "point", "nearly-collinear"])
def test_zero_area_triangles_draw_nothing(mode, vertices):
    """A zero-area triangle covers no pixel and gives no NaN, in every mode."""
    f = frame(mesh(vertices, [[0, 1, 2]]), mode, camera=EYE)
    assert f.coverage.sum() == 0
    assert_finite_frame(f)


def test_zero_area_faces_among_good_ones_change_nothing():
    """Degenerate faces mixed into a sphere change no pixel (normals ignore them, they draw nothing)."""
    v, t = icosphere(2)
    extra = np.array([[0, 0, 0], [t[5, 0], t[5, 0], t[5, 1]], [t[7, 1], t[7, 2], t[7, 1]]])
    with_degenerate = np.vstack([t[:10], extra, t[10:]])
    for mode in ("gouraud", "phong"):
        a = image(mesh(v, t), mode, cull="none")
        b = image(mesh(v, with_degenerate), mode, cull="none")
        assert np.array_equal(a, b)


@pytest.mark.parametrize("mode", ["flat", "gouraud", "phong"])
def test_duplicate_vertices_are_welded(mode):
    """A sphere whose every triangle has its own three vertices renders like the shared one (SPEC: same
    position counts as one vertex for normals)."""
    v, t = icosphere(2)
    split_v = v[t.reshape(-1)]
    split_t = np.arange(len(split_v)).reshape(-1, 3)
    a = image(mesh(v, t), mode)
    b = image(mesh(split_v, split_t), mode)
    measure(f"welded vs split max diff ({mode})", int(np.abs(a.astype(int) - b).max()), 0, "8-bit units")
    assert np.array_equal(a, b)


@pytest.mark.parametrize("mode", ["flat", "phong"])
def test_duplicate_faces_draw_like_one(mode):
    """Every face twice (open mesh of doubled faces): the same image; the second copy loses every tie."""
    v, t = icosphere(2)
    single = image(mesh(v, t), mode, cull="back")
    doubled_mesh = mesh(v, np.repeat(t, 2, axis=0))
    f = frame(doubled_mesh, mode, cull="back")
    assert f.stats["samples_written"] == f.stats["pixels_covered"], "a tie overwrote the first drawn face"
    assert np.array_equal(image(doubled_mesh, mode, cull="back"), single)


def _sliver(aspect, direction, length):
    """A triangle `length` pixels long and length / aspect wide, along `direction`."""
    d = np.array(direction, float) / np.linalg.norm(direction)
    n = np.array([-d[1], d[0]])
    origin = np.array([1.3, 1.7])
    return np.array([origin, origin + length * d, origin + 0.5 * length * d + (length / aspect) * n])


@pytest.mark.parametrize("aspect", [1e3, 1e5, pytest.param(1e7, marks=pytest.mark.slow), 3e7])
@pytest.mark.parametrize("direction", [(1, 0), (0, 1), (1, 0.37)], ids=["horizontal", "vertical", "diagonal"])
@pytest.mark.parametrize("perspective", [True, False])
def test_slivers_cover_exactly_and_interpolate_convexly(aspect, direction, perspective):
    """Slivers of aspect 1e3..3e7: coverage equals the exact integer top-left test, and every sampled
    value is within the vertices' range and within 1e-6 of exact barycentric evaluation."""
    length = 1500.0
    xy = _sliver(aspect, direction, length)
    width = int(xy[:, 0].max()) + 3
    height = int(xy[:, 1].max()) + 3
    values = np.array([[0.0, 1.0, -3.0], [5.0, -1.0, 2.0], [1.0, 0.5, 0.25]])
    inv_w = np.array([1.0, 0.05, 0.4]) if perspective else np.ones(3)
    z = np.array([-0.5, 0.9, 0.1])
    depth, tri_id, gbuf, _ = raster(xy, [[0, 1, 2]], width, height, z=z, inv_w=inv_w, channels=values,
                                    perspective=perspective)
    covered = tri_id >= 0
    assert np.array_equal(covered, brute_force_coverage(xy, width, height))
    if not covered.any():
        measure(f"sliver {aspect:g} {direction} covered pixels", 0)
        return
    got = gbuf[covered]
    assert np.all(got >= values.min(axis=0) - 1e-12) and np.all(got <= values.max(axis=0) + 1e-12)
    lam = barycentric_at_centres(xy, width, height)[covered]
    weights = lam * inv_w
    expected = weights @ values / weights.sum(axis=1, keepdims=True)
    err = float(np.abs(got - expected).max() / np.abs(values).max())
    measure(f"sliver aspect {aspect:g} {direction} persp={perspective}: max rel. error vs barycentric", err, 1e-6)
    assert err <= 1e-6
    assert np.abs(depth[covered] - lam @ z).max() <= 1e-9


@pytest.mark.parametrize("seed", [0, 1, pytest.param(2, marks=pytest.mark.slow), pytest.param(3, marks=pytest.mark.slow)])
def test_sub_pixel_triangles_cover_exactly(seed):
    """300 random triangles smaller than a pixel: each covers exactly the centres the exact test says
    (0 or 1 pixel, never a spurious neighbour)."""
    rng = np.random.default_rng(seed)
    for _ in range(300):
        centre = rng.uniform(1, 7, 2)
        xy = centre + rng.uniform(-0.6, 0.6, (3, 2))
        _, tri_id, _, _ = raster(xy, [[0, 1, 2]], 8, 8)
        assert np.array_equal(tri_id >= 0, brute_force_coverage(xy, 8, 8))


@pytest.mark.parametrize("offset", [0.5, 0.0, 0.25], ids=["on-centres", "on-corners", "quarter"])
@pytest.mark.parametrize("n_bands", [1, 3])
def test_grid_tiling_with_vertices_on_pixel_centres_covers_every_pixel_once(offset, n_bands):
    """A grid of quads (two triangles, both diagonals alternating) whose vertices lie exactly on pixel
    centres (or corners): every pixel inside is covered exactly once, none outside."""
    size, cell = 20, 3
    xs = offset + np.arange(0, size + 1, cell, dtype=float)
    gx, gy = np.meshgrid(xs, xs)
    xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
    n = len(xs)
    tris = []
    for j in range(n - 1):
        for i in range(n - 1):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i
            tris += [[a, b, c], [a, c, d]] if (i + j) % 2 else [[a, b, d], [b, c, d]]
    w = int(xs[-1]) + 2
    _, tri_id, _, counters = raster(xy, tris, w, w, n_bands=n_bands)
    centres = np.arange(w) + 0.5
    lo, hi = xs[0], xs[-1]
    inside_1d = (centres >= lo) & (centres < hi)   # top-left rule: left/top boundary in, right/bottom out
    expected = inside_1d[:, None] & inside_1d[None, :]
    assert np.array_equal(tri_id >= 0, expected)
    assert counters[:, 0].sum() == expected.sum(), "a pixel centre on a shared edge was drawn twice"


def test_fan_of_64_triangles_around_a_pixel_centre_covers_it_once():
    """64 thin triangles meeting exactly at a pixel centre: that centre (and every other) drawn once."""
    c = np.array([10.5, 10.5])
    angles = np.linspace(0, 2 * np.pi, 65)[:-1]
    ring = c + 9.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    xy = np.vstack([c, ring])
    tris = [[0, 1 + k, 1 + (k + 1) % 64] for k in range(64)]
    _, tri_id, _, counters = raster(xy, tris, 21, 21)
    assert tri_id[10, 10] >= 0
    assert counters[:, 0].sum() == (tri_id >= 0).sum()
