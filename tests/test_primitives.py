"""polyshade.primitives: counts, closedness, outward winding, exact positions, determinism."""
import importlib.util
import math
import pathlib
import time

import numpy as np
import pytest

from polyshade import primitives

ROOT = pathlib.Path(__file__).resolve().parent.parent

# name -> (generator call, expected (n_vertices, n_triangles), convex?)
SHAPES = {
    "icosphere0": (lambda: primitives.icosphere(0), (12, 20), True),
    "icosphere3": (lambda: primitives.icosphere(3, radius=2.5), (642, 1280), True),
    "uv_sphere": (lambda: primitives.uv_sphere(7, 11, radius=0.5), (2 + 6 * 11, 2 * 11 * 6), True),
    "uv_sphere_min": (lambda: primitives.uv_sphere(2, 3), (5, 6), True),
    "torus": (lambda: primitives.torus(1.0, 0.3, 20, 9), (180, 360), False),
    "cube": (lambda: primitives.cube(3.0), (8, 12), True),
    "ellipsoid": (lambda: primitives.ellipsoid(2, (2.0, 1.0, 0.5)), (162, 320), True),
    "bowl": (lambda: primitives.bowl(1.0, 0.25, 5, 16), (2 * (5 * 16 + 1), 2 * 16 * 9 + 2 * 16), False),
}


def signed_volume(vertices, triangles):
    """Sum of the signed volumes of the tetrahedra (origin, v0, v1, v2): > 0 for outward winding."""
    v0, v1, v2 = (vertices[triangles[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() / 6.0)


def face_cross(vertices, triangles):
    v0, v1, v2 = (vertices[triangles[:, k]] for k in range(3))
    return np.cross(v1 - v0, v2 - v0), (v0 + v1 + v2) / 3.0


@pytest.fixture(params=sorted(SHAPES))
def shape(request):
    make, counts, convex = SHAPES[request.param]
    vertices, triangles = make()
    return request.param, vertices, triangles, counts, convex


def test_types_and_counts(shape):
    name, vertices, triangles, (n_vertices, n_triangles), _ = shape
    assert vertices.dtype == np.float64 and triangles.dtype == np.int32
    assert vertices.flags.c_contiguous and triangles.flags.c_contiguous
    assert vertices.shape == (n_vertices, 3) and triangles.shape == (n_triangles, 3), name
    assert triangles.min() == 0 and triangles.max() == n_vertices - 1  # every vertex used
    assert np.isfinite(vertices).all()


def test_closed_and_consistently_wound(shape):
    """Every directed edge once, and its reverse once: closed, and neighbours agree on the winding."""
    name, _, triangles, _, _ = shape
    t = triangles.astype(np.int64)
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    n = int(t.max()) + 1
    keys = directed[:, 0] * n + directed[:, 1]
    reverse = directed[:, 1] * n + directed[:, 0]
    assert len(np.unique(keys)) == len(keys), f"{name}: a directed edge is used twice"
    assert np.isin(reverse, keys).all(), f"{name}: an edge has no opposite (hole or flipped face)"


def test_outward_winding(shape):
    name, vertices, triangles, _, convex = shape
    assert signed_volume(vertices, triangles) > 0.0, name
    if convex:  # every face normal points away from the centre
        normal, centroid = face_cross(vertices, triangles)
        assert (np.einsum("ij,ij->i", normal, centroid) > 0.0).all(), name


def test_no_degenerate_triangles_or_duplicate_vertices(shape):
    name, vertices, triangles, _, _ = shape
    normal, _ = face_cross(vertices, triangles)
    scale = np.ptp(vertices, axis=0).max()
    areas = 0.5 * np.linalg.norm(normal, axis=1)
    assert areas.min() > 1e-6 * scale * scale, name
    assert len(np.unique(vertices, axis=0)) == len(vertices), f"{name}: duplicate vertex positions"
    assert (np.sort(triangles, axis=1)[:, :2] != np.sort(triangles, axis=1)[:, 1:]).all()


def test_deterministic(shape):
    name, vertices, triangles, _, _ = shape
    again_vertices, again_triangles = SHAPES[name][0]()
    assert np.array_equal(vertices, again_vertices) and np.array_equal(triangles, again_triangles)


@pytest.mark.parametrize("level", range(5))
def test_icosphere_on_the_sphere(level):
    vertices, triangles = primitives.icosphere(level, radius=1.7)
    assert len(triangles) == 20 * 4 ** level and len(vertices) == 10 * 4 ** level + 2
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), 1.7, rtol=1e-14)


def test_icosphere_volume_converges():
    volumes = [signed_volume(*primitives.icosphere(level)) for level in range(6)]
    assert all(a < b for a, b in zip(volumes, volumes[1:]))  # inscribed polyhedra grow
    assert abs(volumes[-1] - 4.0 / 3.0 * math.pi) < 1e-3 * 4.0 / 3.0 * math.pi


def test_icosphere_is_regular_at_level_zero():
    vertices, triangles = primitives.icosphere(0)
    edges = np.linalg.norm(vertices[triangles] - vertices[np.roll(triangles, 1, axis=1)], axis=2)
    np.testing.assert_allclose(edges, edges[0, 0], rtol=1e-14)


def test_icosphere_level8_is_fast():
    start = time.perf_counter()
    vertices, triangles = primitives.icosphere(8)
    elapsed = time.perf_counter() - start
    assert triangles.shape == (1_310_720, 3) and vertices.shape == (655_362, 3)
    assert elapsed < 2.0, f"icosphere(8) took {elapsed:.2f} s"


def test_uv_sphere_on_the_sphere_with_single_poles():
    vertices, _ = primitives.uv_sphere(9, 14, radius=3.0)
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), 3.0, rtol=1e-14)
    assert (vertices[:, 1] == 3.0).sum() == 1 and (vertices[:, 1] == -3.0).sum() == 1


def test_ellipsoid_on_the_surface():
    radii = np.array([2.0, 1.0, 0.5])
    vertices, triangles = primitives.ellipsoid(3, radii)
    np.testing.assert_allclose(np.sum((vertices / radii) ** 2, axis=1), 1.0, rtol=1e-13)
    assert np.array_equal(triangles, primitives.icosphere(3)[1])


def test_torus_on_the_surface_and_volume():
    big_r, small_r = 1.5, 0.4
    vertices, triangles = primitives.torus(big_r, small_r, 64, 32)
    rho = np.hypot(vertices[:, 0], vertices[:, 1])
    np.testing.assert_allclose(np.hypot(rho - big_r, vertices[:, 2]), small_r, rtol=1e-13)
    exact = 2.0 * math.pi ** 2 * big_r * small_r ** 2
    assert abs(signed_volume(vertices, triangles) - exact) < 0.01 * exact


def test_cube_corners_and_volume():
    vertices, triangles = primitives.cube(3.0)
    assert set(map(tuple, np.abs(vertices))) == {(1.5, 1.5, 1.5)}
    assert signed_volume(vertices, triangles) == pytest.approx(27.0, rel=1e-14)


def test_bowl_is_concave_with_the_expected_volume():
    outer, thickness = 1.0, 0.25
    vertices, triangles = primitives.bowl(outer, thickness, 24, 96)
    radius = np.linalg.norm(vertices, axis=1)
    on_a_shell = np.isclose(radius, outer, rtol=1e-13) | np.isclose(radius, outer - thickness, rtol=1e-13)
    assert on_a_shell.all() and (vertices[:, 1] <= 0.0).all()
    exact = 2.0 / 3.0 * math.pi * (outer ** 3 - (outer - thickness) ** 3)
    assert abs(signed_volume(vertices, triangles) - exact) < 0.01 * exact
    normal, centroid = face_cross(vertices, triangles)
    facing_centre = np.einsum("ij,ij->i", normal, centroid) < 0.0
    assert facing_centre.any()  # the inside faces the centre: not convex
    rim = np.all(vertices[triangles][:, :, 1] == 0.0, axis=1)
    assert rim.sum() == 2 * 96 and (normal[rim][:, 1] > 0.0).all()  # flat rim faces up


@pytest.mark.parametrize("call", [
    lambda: primitives.icosphere(-1),
    lambda: primitives.uv_sphere(1, 8),
    lambda: primitives.uv_sphere(4, 2),
    lambda: primitives.torus(1.0, 1.0, 8, 8),
    lambda: primitives.cube(0.0),
    lambda: primitives.ellipsoid(1, (1.0, 0.0, 1.0)),
    lambda: primitives.bowl(1.0, 1.0),
])
def test_bad_arguments_raise(call):
    with pytest.raises(ValueError):
        call()


def load_make_meshes():
    spec = importlib.util.spec_from_file_location("make_meshes", ROOT / "meshes" / "make_meshes.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_obj_text_round_trips():
    make_meshes = load_make_meshes()
    vertices, triangles = primitives.torus(1.0, 0.35, 12, 6)
    text = make_meshes.obj_text(vertices, triangles, ["test"])
    v = np.array([line.split()[1:] for line in text.splitlines() if line.startswith("v ")], dtype=np.float64)
    f = np.array([line.split()[1:] for line in text.splitlines() if line.startswith("f ")], dtype=np.int64) - 1
    # %.9g: 9 significant digits, a relative error of at most 5e-9.
    np.testing.assert_allclose(v, vertices, rtol=0.0, atol=5e-9 * np.abs(vertices).max())
    assert np.array_equal(f, triangles)
    assert "-0 " not in text and not text.endswith("\n\n")


def test_sample_meshes_are_small_and_deterministic():
    make_meshes = load_make_meshes()
    first = [make_meshes.obj_text(v, t, [d]) for _, d, (v, t) in make_meshes.sample_meshes()]
    second = [make_meshes.obj_text(v, t, [d]) for _, d, (v, t) in make_meshes.sample_meshes()]
    assert first == second
    assert max(len(text) for text in first) < 200_000
