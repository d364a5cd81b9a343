"""The edge walker against independent oracles: coverage (fill rule), interpolation, depth test."""
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from rasterhelp import barycentric_at_centres, brute_force_coverage, raster

SETTINGS = settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])

# Coordinates on the 1/256 grid hit pixel centres and edges exactly far more often than random
# floats do, which is where fill-rule bugs live; plain floats check the snapping path.
grid_coord = st.integers(-4 * 256, 36 * 256).map(lambda v: v / 256.0)
float_coord = st.floats(-4.0, 36.0, allow_nan=False)
half_coord = st.integers(-8, 72).map(lambda v: v / 2.0)
coord = st.one_of(grid_coord, float_coord, half_coord)


@SETTINGS
@given(st.lists(st.tuples(coord, coord), min_size=3, max_size=3))
def test_single_triangle_covers_exactly_the_brute_force_centres(points):
    xy = np.array(points)
    _, tri_id, _, counters = raster(xy, [[0, 1, 2]], 32, 32)
    expected = brute_force_coverage(xy, 32, 32)
    assert np.array_equal(tri_id >= 0, expected)
    assert counters[0, 0] == expected.sum()


def test_known_small_triangle_coverage():
    # Legs on pixel edges, diagonal x + y = 4 through the centres with i + j = 3. In the first
    # triangle the interior lies left of the diagonal (a right edge: centres on it are not drawn),
    # in the mirrored one right of it (a left edge: they are).
    _, tri_id, _, _ = raster([(0.0, 0.0), (4.0, 0.0), (0.0, 4.0)], [[0, 1, 2]], 4, 4)
    assert np.array_equal(tri_id >= 0, np.array([[1, 1, 1, 0],
                                                 [1, 1, 0, 0],
                                                 [1, 0, 0, 0],
                                                 [0, 0, 0, 0]], bool))
    _, tri_id, _, _ = raster([(4.0, 0.0), (4.0, 4.0), (0.0, 4.0)], [[0, 1, 2]], 4, 4)
    assert np.array_equal(tri_id >= 0, np.array([[0, 0, 0, 1],
                                                 [0, 0, 1, 1],
                                                 [0, 1, 1, 1],
                                                 [1, 1, 1, 1]], bool))
    # A horizontal top edge through centres is drawn, a horizontal bottom edge is not.
    _, tri_id, _, _ = raster([(0.0, 0.5), (4.0, 0.5), (0.0, 2.5)], [[0, 1, 2]], 4, 4)
    assert (tri_id[0, :2] >= 0).all() and not (tri_id[2] >= 0).any()


def _jittered_tiling(rng, width, height, cells_x, cells_y, snap_to_half):
    """A mesh of 2 * cells triangles tiling a rectangle larger than the screen, with jittered
    interior vertices and random diagonals. Returns (xy (k,2), tris (T,3))."""
    xs = np.linspace(-1.5, width + 1.5, cells_x + 1)
    ys = np.linspace(-1.5, height + 1.5, cells_y + 1)
    gx, gy = np.meshgrid(xs, ys)
    step_x, step_y = xs[1] - xs[0], ys[1] - ys[0]
    jitter = rng.uniform(-0.3, 0.3, size=gx.shape + (2,))
    jitter[[0, -1], :, :] = 0.0
    jitter[:, [0, -1], :] = 0.0
    px = gx + jitter[..., 0] * step_x
    py = gy + jitter[..., 1] * step_y
    if snap_to_half:  # put many vertices exactly on pixel centres and pixel edges
        px = np.round(px * 2) / 2
        py = np.round(py * 2) / 2
    xy = np.stack([px.ravel(), py.ravel()], axis=1)
    def area2(t):
        (x0, y0), (x1, y1), (x2, y2) = xy[t]
        return (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)

    tris = []
    for j in range(cells_y):
        for i in range(cells_x):
            a = j * (cells_x + 1) + i
            b, c, d = a + 1, a + cells_x + 1, a + cells_x + 2
            splits = [[[a, b, d], [a, d, c]], [[a, b, c], [b, d, c]]]
            if rng.random() < 0.5:
                splits.reverse()
            # A jittered quad may be non-convex; its reflex diagonal would fold one triangle over
            # the other, which is not a tiling. Take a diagonal that keeps both the same way round.
            for split in splits:
                if all(area2(t) > 0 for t in split):
                    tris += split
                    break
            else:
                raise AssertionError("jitter made a quad that cannot be split into a tiling")
    return xy, np.array(tris)


@SETTINGS
@given(st.integers(0, 2 ** 32 - 1), st.integers(1, 9), st.integers(1, 9), st.booleans(), st.integers(1, 3))
def test_tiling_covers_every_pixel_exactly_once(seed, cells_x, cells_y, snap_to_half, n_bands):
    rng = np.random.default_rng(seed)
    width, height = 23, 17
    xy, tris = _jittered_tiling(rng, width, height, cells_x, cells_y, snap_to_half)
    # Equal depth everywhere: a pixel drawn twice would still be counted twice by counters[:, 0].
    _, tri_id, _, counters = raster(xy, tris, width, height, n_bands=n_bands)
    assert (tri_id >= 0).all(), "crack: a pixel no triangle covered"
    assert counters[:, 0].sum() == width * height, "a pixel was covered by two triangles"


def test_fan_around_a_pixel_centre_covers_it_once():
    # Eight triangles meeting exactly at the pixel centre (5.5, 5.5): exactly one of them owns it.
    centre = (5.5, 5.5)
    ring = [(3.5, 3.5), (5.5, 2.5), (7.5, 3.5), (8.5, 5.5), (7.5, 7.5), (5.5, 8.5), (3.5, 7.5), (2.5, 5.5)]
    xy = np.array([centre] + ring)
    tris = [[0, 1 + i, 1 + (i + 1) % 8] for i in range(8)]
    _, tri_id, _, counters = raster(xy, tris, 11, 11)
    union = np.zeros((11, 11), bool)
    for t in range(8):
        union |= brute_force_coverage(xy[tris[t]], 11, 11)
    assert np.array_equal(tri_id >= 0, union)
    assert counters[0, 0] == union.sum()


@pytest.mark.parametrize("perspective", [True, False])
@SETTINGS
@given(points=st.lists(st.tuples(float_coord, float_coord), min_size=3, max_size=3),
       values=st.lists(st.floats(-10, 10), min_size=9, max_size=9),
       inv_w=st.lists(st.floats(0.05, 20.0), min_size=3, max_size=3))
def test_interpolation_matches_exact_barycentric(perspective, points, values, inv_w):
    xy = np.array(points)
    values = np.array(values).reshape(3, 3)
    inv_w = np.array(inv_w)
    z = np.array([-0.5, 0.1, 0.7])
    depth, tri_id, gbuf, _ = raster(xy, [[0, 1, 2]], 32, 32, z=z, inv_w=inv_w, channels=values,
                                    perspective=perspective)
    covered = tri_id >= 0
    if not covered.any():
        return
    lam = barycentric_at_centres(xy, 32, 32)[covered]
    if perspective:
        weights = lam * inv_w
        expected = weights @ values / weights.sum(axis=1, keepdims=True)
    else:
        expected = lam @ values
    scale = np.abs(values).max() + 1e-300
    assert np.abs(gbuf[covered] - expected).max() <= 1e-5 * scale + 1e-12
    assert np.abs(depth[covered] - lam @ z).max() <= 1e-9


@pytest.mark.parametrize("span", [8192, 16384])
@pytest.mark.parametrize("perspective", [True, False])
def test_long_span_does_not_drift(span, perspective):
    """Incremental stepping over one long span stays within 1e-9 of direct evaluation.

    Each step adds one rounding error of at most 2**-53 * |q|, so after n steps the drift is about
    n * 1.1e-16 * max|q|: 1e-12 of the value range at n = 8192. We assert 1e-9 and report the figure.
    """
    width, height = span, 2
    xy = np.array([(0.0, -0.1), (span + 0.3, 0.52), (-0.2, 2.6)])
    values = np.array([[1.0, -3.0, 0.25], [7.5, 2.0, -1.0], [-2.0, 0.5, 4.0]])
    inv_w = np.array([1.0, 0.01, 0.5]) if perspective else np.ones(3)
    z = np.array([-0.9, 0.99, 0.3])
    depth, tri_id, gbuf, _ = raster(xy, [[0, 1, 2]], width, height, z=z, inv_w=inv_w, channels=values,
                                    perspective=perspective)
    covered = tri_id >= 0
    row0 = covered[0]
    assert row0.sum() > 0.9 * span, "the test triangle should give one long span"
    lam = barycentric_at_centres(xy, width, height)[covered]
    if perspective:
        weights = lam * inv_w
        expected = weights @ values / weights.sum(axis=1, keepdims=True)
    else:
        expected = lam @ values
    drift = np.abs(gbuf[covered] - expected).max() / np.abs(values).max()
    depth_drift = np.abs(depth[covered] - lam @ z).max()
    print(f"span {span} perspective={perspective}: max relative channel drift {drift:.2e}, depth {depth_drift:.2e}")
    assert drift < 1e-9
    assert depth_drift < 1e-9


def test_depth_test_is_strict_and_nearest_wins():
    xy = [(0, 0), (8, 0), (0, 8)]
    tris = [[0, 1, 2], [3, 4, 5], [6, 7, 8]]
    xy3 = np.array(xy * 3, dtype=np.float64)
    # Triangles 0 and 1 at equal depth: the first drawn keeps the pixel; triangle 2 is nearer.
    z = np.array([0.5] * 6 + [0.2] * 3)
    _, tri_id, _, _ = raster(xy3, tris[:2], 8, 8, z=z)
    assert set(np.unique(tri_id[tri_id >= 0])) == {0}
    _, tri_id, _, _ = raster(xy3, tris, 8, 8, z=z)
    assert set(np.unique(tri_id[tri_id >= 0])) == {2}


def test_beyond_far_plane_is_not_drawn():
    xy = np.array([(0.0, 0.0), (16.0, 0.0), (0.0, 16.0)])
    # z_ndc crosses 1 along x: only the part with z <= 1 is drawn.
    z = np.array([0.0, 2.0, 0.0])
    depth, tri_id, _, _ = raster(xy, [[0, 1, 2]], 16, 16, z=z)
    drawn = tri_id >= 0
    assert drawn.any() and (depth[drawn] <= 1.0).all()
    assert not drawn[0, 9:].any()  # z = 2 * (x / 16) > 1 for x > 8


def test_back_facing_triangles_take_back_channels():
    xy = np.array([(0.0, 0.0), (8.0, 0.0), (0.0, 8.0)])
    front = np.ones((3, 3))
    back = -np.ones((3, 3))
    _, tri_id, gbuf, _ = raster(xy, [[0, 1, 2]], 8, 8, channels=front, channels_back=back, facing=[-1])
    assert (gbuf[tri_id >= 0] == -1.0).all()


def test_band_count_does_not_change_the_result():
    rng = np.random.default_rng(7)
    xy = rng.uniform(-5, 45, size=(60, 2))
    tris = rng.integers(0, 60, size=(20, 3))
    z = rng.uniform(-1, 1, size=60)
    values = rng.uniform(size=(60, 3))
    results = [raster(xy, tris, 40, 37, z=z, channels=values, n_bands=b)[:3] for b in (1, 2, 5, 37)]
    for depth, tri_id, gbuf in results[1:]:
        assert np.array_equal(depth, results[0][0])
        assert np.array_equal(tri_id, results[0][1])
        assert np.array_equal(gbuf, results[0][2])


@pytest.mark.parametrize("perspective", [True, False])
@pytest.mark.parametrize("n_channels", [3, 6, 9])
def test_visibility_pass_gives_the_same_bits_and_counts(perspective, n_channels):
    """Two walks (visibility, then channels of the visible fragments) = one walk, to the bit.

    With six channels the one walk is raster_rows' six-channel sweep (one loop a span), and the
    two walks its general loops: this also checks that the two write the same bits."""
    rng = np.random.default_rng(11)
    xy = rng.uniform(-5, 45, size=(90, 2))
    tris = rng.integers(0, 90, size=(40, 3))     # heavy overlap, with ties in depth
    z = np.round(rng.uniform(-1, 1.2, size=90), 1)
    inv_w = rng.uniform(0.2, 2.0, size=90)
    values = rng.uniform(-1, 1, size=(90, n_channels))
    back = rng.uniform(-1, 1, size=(90, n_channels))
    facing = np.where(rng.uniform(size=40) < 0.5, 1, -1)
    one, two = (raster(xy, tris, 40, 37, z=z, inv_w=inv_w, channels=values, channels_back=back, facing=facing,
                       perspective=perspective, n_bands=3, visibility_pass=v) for v in (False, True))
    covered = one[1] >= 0
    assert covered.sum() > 500
    assert np.array_equal(one[0], two[0]) and np.array_equal(one[1], two[1])
    assert np.array_equal(one[2][covered], two[2][covered])
    assert np.array_equal(one[3], two[3])


@pytest.mark.parametrize("perspective", [True, False])
@pytest.mark.parametrize("xy", [
    [(0.0, 0.3), (2000.0, 1.1), (1.0, 0.9)],          # aspect ratio ~ 4000:1, horizontal
    [(0.2, 0.0), (1.4, 1999.0), (0.9, 3.0)],          # vertical sliver, one pixel wide
    [(0.0, 0.0), (2047.7, 3.2), (2047.9, 3.21)],       # a needle along the image
], ids=["horizontal", "vertical", "needle"])
def test_long_thin_triangles_interpolate_exactly(perspective, xy):
    xy = np.array(xy)
    width = int(xy[:, 0].max()) + 2
    height = int(xy[:, 1].max()) + 2
    values = np.array([[0.0, 1.0, -2.0], [5.0, -1.0, 3.0], [1.0, 0.5, 0.25]])
    inv_w = np.array([1.0, 0.02, 0.4]) if perspective else np.ones(3)
    _, tri_id, gbuf, _ = raster(xy, [[0, 1, 2]], width, height, inv_w=inv_w, channels=values,
                                perspective=perspective)
    covered = tri_id >= 0
    assert np.array_equal(covered, brute_force_coverage(xy, width, height))
    if not covered.any():
        return
    lam = barycentric_at_centres(xy, width, height)[covered]
    weights = lam * inv_w
    expected = weights @ values / weights.sum(axis=1, keepdims=True)
    assert np.abs(gbuf[covered] - expected).max() <= 1e-5 * np.abs(values).max()


# Fixed-point coordinates anywhere inside the guard band (|x|, |y| < 2**28 units), with the values
# the float64 quotients get wrong most easily: exact multiples, and the largest magnitudes.
fixed_coord = st.one_of(st.integers(-2 ** 28, 2 ** 28), st.integers(-4096, 4096),
                        st.sampled_from([-2 ** 28, 2 ** 28 - 1, -1, 0, 1, 127, 128, 129, 255, 256]))


@settings(deadline=None, max_examples=400)
@given(fixed_coord, fixed_coord, fixed_coord, st.integers(1, 2 ** 28), st.integers(-2 ** 20, 2 ** 20))
@example(-113070117, -109242155, 177376171, 3, -972393)  # the float quotient's ceiling is 1 short
def test_edge_start_is_the_exact_integer_dda_state(xa, ya, xb, rise, row):
    """The DDA state comes from float64 quotients corrected in integers: it must be the exact state
    that integer division gives, for any edge and scanline inside the guard band."""
    from polyshade.kernels.edgewalk import HALF, SUBPIXEL, _edge_start

    yb = ya + rise
    d = SUBPIXEL * rise
    n = (xa - HALF) * rise + (row * SUBPIXEL + HALF - ya) * (xb - xa)
    q = -((-n) // d)
    step = SUBPIXEL * (xb - xa)
    expected = (q, q * d - n, step // d, step - (step // d) * d, d)
    assert tuple(int(v) for v in _edge_start(xa, ya, xb, yb, row)) == expected
    assert tuple(int(v) for v in getattr(_edge_start, "py_func", _edge_start)(xa, ya, xb, yb, row)) == expected
