"""Normals: hand-computed values on small meshes, crease angle, fallbacks, orientation, caching."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from polyshade.errors import MeshError, SceneError
from polyshade.mesh import Mesh

# A unit cube, 8 shared vertices, 12 outward (counter-clockwise seen from outside) triangles.
CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
CUBE_QUADS = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 4, 7, 3]]
CUBE_T = np.array([t for q in CUBE_QUADS for t in ([q[0], q[1], q[2]], [q[0], q[2], q[3]])])


def normal_at(shading, position, triangle):
    """The shading normal at the corner of ``triangle`` that lies at ``position``."""
    for k in shading.triangles[triangle]:
        if np.array_equal(shading.positions[k], position):
            return shading.normals[k]
    raise AssertionError("position not a corner of that triangle")


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def test_face_normals_and_shapes():
    mesh = Mesh.from_arrays([[0, 0, 0], [2, 0, 0], [0, 3, 0], [5, 5, 5]], [[0, 1, 2], [0, 2, 1], [0, 0, 3]])
    s = mesh.shading()
    np.testing.assert_array_equal(s.face_normals, [[0, 0, 1], [0, 0, -1], [0, 0, 0]])
    for array in (s.positions, s.normals, s.triangles, s.face_normals):
        assert array.flags.c_contiguous
    assert s.triangles.dtype == np.int32 and s.normals.dtype == np.float64
    assert not np.isnan(s.normals).any()
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0)


# Two triangles at a vertex O = origin: A in the xy-plane (area 2, angle 90 deg at O), B in the
# xz-plane (area 0.5, angle 45 deg at O).  Face normals: A +z, B +y
# (cross((0,0,1), (1,0,1)) = (0,1,0)).
HINGE_V = [[0, 0, 0], [2, 0, 0], [0, 2, 0], [1, 0, 1], [0, 0, 1]]
HINGE_T = [[0, 1, 2], [0, 4, 3]]


def test_face_normals_of_hinge():
    s = Mesh.from_arrays(HINGE_V, HINGE_T).shading()
    np.testing.assert_allclose(s.face_normals, [[0, 0, 1], [0, 1, 0]], atol=1e-15)


@pytest.mark.parametrize("mode, expected", [
    ("mean", unit([0, 1, 1])),                # 1 * (+z) + 1 * (+y)
    ("area", unit([0, 0.5, 2])),              # 2 * (+z) + 0.5 * (+y)
    ("angle", unit([0, math.pi / 4, math.pi / 2])),  # 90 deg * (+z) + 45 deg * (+y)
])
def test_weighted_vertex_normals(mode, expected):
    s = Mesh.from_arrays(HINGE_V, HINGE_T).shading(mode)
    np.testing.assert_allclose(normal_at(s, [0, 0, 0], 0), expected, atol=1e-15)
    np.testing.assert_allclose(normal_at(s, [0, 0, 0], 1), expected, atol=1e-15)
    # vertex 1 only touches face A
    np.testing.assert_allclose(normal_at(s, [2, 0, 0], 0), [0, 0, 1], atol=1e-15)


def test_cube_without_crease_is_averaged():
    s = Mesh.from_arrays(CUBE_V, CUBE_T).shading()
    assert len(s.positions) == 8
    corner = normal_at(s, [1, 1, 1], 2)
    # triangles at (1,1,1) after the fan split: top 2 (+z), back 1 (+y: quad 2,3,7,6 splits into
    # (2,3,7) and (2,7,6)), right 2 (+x) -> mean of 5 unit normals
    np.testing.assert_allclose(corner, unit([2, 1, 2]))


def test_cube_with_crease_30_keeps_sharp_edges():
    s = Mesh.from_arrays(CUBE_V, CUBE_T).shading(crease_angle=30)
    assert len(s.positions) == 24  # 8 corners x 3 faces
    for f in range(12):
        for k in s.triangles[f]:
            np.testing.assert_allclose(s.normals[k], s.face_normals[f], atol=1e-15)


def test_crease_angle_includes_faces_within_angle():
    # A roof: two faces meeting at 20 degrees from flat; crease 30 smooths them, crease 10 does not.
    t = math.radians(20)
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, -math.cos(t), math.sin(t)], [1, -math.cos(t), math.sin(t)]]
    tris = [[0, 1, 2], [1, 3, 2], [0, 4, 5], [0, 5, 1]]
    mesh = Mesh.from_arrays(v, tris)
    f = mesh.shading().face_normals
    smooth = mesh.shading(crease_angle=30)
    sharp = mesh.shading(crease_angle=10)
    np.testing.assert_allclose(normal_at(smooth, v[0], 0), unit(f[0] + f[2] + f[3]))
    np.testing.assert_allclose(normal_at(sharp, v[0], 0), f[0], atol=1e-15)
    np.testing.assert_allclose(normal_at(sharp, v[0], 2), f[2], atol=1e-15)
    # crease 180 is the same as no crease
    np.testing.assert_allclose(normal_at(mesh.shading(crease_angle=180), v[0], 0), normal_at(mesh.shading(), v[0], 0))


def test_zero_sum_falls_back_to_face_normals():
    # Two coincident triangles with opposite winding: their normals cancel at every vertex.
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    s = Mesh.from_arrays(v, [[0, 1, 2], [0, 2, 1]]).shading()
    assert not np.isnan(s.normals).any()
    assert len(s.positions) == 6  # each vertex split per corner
    for f in range(2):
        for k in s.triangles[f]:
            np.testing.assert_array_equal(s.normals[k], s.face_normals[f])


def test_degenerate_faces_contribute_nothing_and_stay_finite():
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [5, 5, 5]]
    s = Mesh.from_arrays(v, [[0, 1, 2], [0, 1, 3], [4, 4, 4]]).shading("area")
    np.testing.assert_allclose(normal_at(s, v[0], 1), [0, 0, 1])  # the collinear face adds nothing
    np.testing.assert_array_equal(s.face_normals[1:], 0.0)
    assert not np.isnan(s.normals).any()
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0)


def test_uv_seam_duplicates_share_a_normal():
    # The cube with every vertex duplicated per face (as UV seams split them): same normals as shared.
    v = np.array([CUBE_V[i] for q in CUBE_QUADS for i in q])
    t = np.array([[4 * f, 4 * f + 1, 4 * f + 2] for f in range(6)] + [[4 * f, 4 * f + 2, 4 * f + 3] for f in range(6)])
    s = Mesh.from_arrays(v, t).shading()
    assert len(s.positions) == 8
    np.testing.assert_allclose(normal_at(s, [1, 1, 1], 1), unit([2, 1, 2]))


def test_orient_outward_reverses_inside_out_cube():
    inside_out = CUBE_T[:, [0, 2, 1]]
    mesh = Mesh.from_arrays(CUBE_V, inside_out)
    assert mesh.closed and mesh.signed_volume == pytest.approx(-1.0)
    s = mesh.shading(orient_outward=True)
    np.testing.assert_array_equal(s.positions[s.triangles], CUBE_V[inside_out[:, [0, 2, 1]]])
    np.testing.assert_allclose(s.face_normals[0], [0, 0, -1])  # bottom face points down again
    np.testing.assert_allclose(normal_at(s, [1, 1, 1], 2), unit([2, 1, 2]))
    # without the option, or for an outward cube, nothing is reversed
    np.testing.assert_allclose(mesh.shading().face_normals[0], [0, 0, 1])
    outward = Mesh.from_arrays(CUBE_V, CUBE_T).shading(orient_outward=True)
    np.testing.assert_array_equal(outward.positions[outward.triangles], CUBE_V[CUBE_T])


def test_orient_outward_leaves_open_meshes_alone():
    mesh = Mesh.from_arrays(CUBE_V, CUBE_T[:10, [0, 2, 1]])
    assert not mesh.closed
    s = mesh.shading(orient_outward=True)
    np.testing.assert_array_equal(s.positions[s.triangles], CUBE_V[CUBE_T[:10, [0, 2, 1]]])


def test_file_normals_normalised_zero_and_nan_fall_back():
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]
    normals = [[0, 0, 3], [0, 0, 0], [np.nan, 0, 0], [1, 0, 1]]
    s = Mesh.from_arrays(v, [[0, 1, 2], [1, 3, 2]], file_normals=normals).shading("file", crease_angle=10)
    np.testing.assert_allclose(normal_at(s, v[0], 0), [0, 0, 1])
    np.testing.assert_allclose(normal_at(s, v[1], 0), [0, 0, 1])  # zero -> face normal
    np.testing.assert_allclose(normal_at(s, v[2], 1), [0, 0, 1])  # NaN -> face normal
    np.testing.assert_allclose(normal_at(s, v[3], 1), unit([1, 0, 1]))
    assert not np.isnan(s.normals).any()


def test_file_normals_keep_split_vertices_apart():
    # The same position with two different file normals stays two shading vertices.
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0]]
    fn = [[0, 0, 1], [0, 0, 1], [0, 0, 1], [1, 0, 0]]
    s = Mesh.from_arrays(v, [[0, 1, 2], [3, 1, 2]], file_normals=fn).shading("file")
    assert len(s.positions) == 4
    np.testing.assert_allclose(normal_at(s, v[0], 1), [1, 0, 0])


def test_colors_follow_the_first_file_vertex():
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0]]
    colors = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]]
    s = Mesh.from_arrays(v, [[0, 1, 2], [3, 1, 2]], vertex_colors=colors).shading()
    assert len(s.positions) == 3
    np.testing.assert_array_equal(s.colors[s.triangles[1]], [[1, 0, 0], [0, 1, 0], [0, 0, 1]])
    assert Mesh.from_arrays(v, [[0, 1, 2]]).shading().colors is None


def test_shading_is_cached_per_arguments():
    mesh = Mesh.from_arrays(CUBE_V, CUBE_T)
    assert mesh.shading() is mesh.shading("mean", None, False)
    assert mesh.shading(crease_angle=30) is mesh.shading(crease_angle=30.0)
    assert mesh.shading(crease_angle=30) is not mesh.shading()
    assert not mesh.shading().normals.flags.writeable


def test_shading_option_errors():
    mesh = Mesh.from_arrays(CUBE_V, CUBE_T)
    with pytest.raises(SceneError, match="normals"):
        mesh.shading("smooth")
    with pytest.raises(SceneError, match="crease_angle"):
        mesh.shading(crease_angle=-5)
    with pytest.raises(MeshError, match="no vertex normals"):
        mesh.shading("file")


def test_real_mesh_shading_is_finite_and_unit():
    from pathlib import Path

    from polyshade.mesh import load_mesh

    path = Path(__file__).resolve().parents[1].parent / "shared" / "meshes" / "fandisk.obj"
    if not path.exists():
        pytest.skip(f"../shared/meshes not found: {path.parent}")
    mesh = load_mesh(path)
    for s in (mesh.shading(), mesh.shading("angle", crease_angle=40), mesh.shading("area")):
        assert np.isfinite(s.normals).all()
        np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0)
        np.testing.assert_array_equal(s.positions[s.triangles], mesh.vertices[mesh.triangles])
    # a CAD part with sharp edges: the crease angle adds shading vertices along them
    assert len(mesh.shading(crease_angle=40).positions) > len(mesh.shading().positions)


@pytest.mark.parametrize("per_corner", [True, False])
def test_welded_vertex_sums_are_bincounts_bit_for_bit(per_corner):
    from polyshade.normals import _welded_vertex_sums

    rng = np.random.default_rng(11)
    n_welded, m = 50, 400
    corner_welded = rng.integers(0, n_welded - 5, 3 * m).astype(np.int32)  # the last 5 unused
    face_normals = rng.normal(size=(m, 3))
    # One weight per corner (angle), or one per face for its three corners (mean, area).
    weight = rng.uniform(0.0, 3.0, (m, 3 if per_corner else 1))
    sums, weight_sums, count = _welded_vertex_sums(corner_welded, face_normals, weight, n_welded)
    corner_weight = np.broadcast_to(weight, (m, 3)).reshape(-1)
    contrib = np.repeat(face_normals, 3, axis=0) * corner_weight[:, None]
    expected = np.stack([np.bincount(corner_welded, weights=contrib[:, j], minlength=n_welded) for j in range(3)],
                        axis=1)
    assert np.array_equal(sums, expected)
    assert np.array_equal(weight_sums, np.bincount(corner_welded, weights=corner_weight, minlength=n_welded))
    assert np.array_equal(count, np.bincount(corner_welded, minlength=n_welded))
    assert not count[-5:].any()


@given(st.lists(st.integers(0, 30), min_size=0, max_size=300))
@settings(max_examples=60, deadline=None)
def test_first_use_order_is_the_stable_sort_by_first_corner(corner_vertex):
    from polyshade.normals import _first_use_order

    corner_vertex = np.array(corner_vertex, np.int32)
    order, first_corner, corner_new = _first_use_order(corner_vertex, 31)
    # The numpy formulation it replaced: every used vertex's first corner, sorted.
    used = np.unique(corner_vertex)
    first = np.array([np.flatnonzero(corner_vertex == v)[0] for v in used], np.int64)
    by_first_use = np.argsort(first, kind="stable")
    assert np.array_equal(order, used[by_first_use])
    assert np.array_equal(first_corner, first[by_first_use])
    new_id = np.full(31, -1)
    new_id[order] = np.arange(len(order))
    assert np.array_equal(corner_new, new_id[corner_vertex]) and corner_new.dtype == np.int32
    # numbered in order of first use: the first corner of new vertex k comes before that of k + 1
    assert np.all(np.diff(first_corner) > 0)


def test_gather_rows_is_fancy_indexing():
    from polyshade.normals import _gather_rows

    rng = np.random.default_rng(3)
    source = rng.normal(size=(40, 3))
    source.setflags(write=False)  # the mesh's vertices are read-only
    rows = rng.integers(0, 40, 100)
    assert np.array_equal(_gather_rows(source, rows), source[rows])
    assert np.array_equal(_gather_rows(source[:0], rows[:0]), np.zeros((0, 3)))


def _unit_rows_reference(vectors, min_length):
    """The scale-safe normalisation written with numpy: divide by the largest |component|, then by
    the length, adding the squares as (x^2 + z^2) + y^2 like the kernel."""
    scale = np.max(np.abs(vectors), axis=1)
    usable = np.isfinite(scale) & (scale > 0.0)
    safe = np.where(usable, scale, 1.0)
    s = np.where(usable[:, None], vectors / safe[:, None], 0.0)
    scaled_length = np.sqrt((s[:, 0] * s[:, 0] + s[:, 2] * s[:, 2]) + s[:, 1] * s[:, 1])
    with np.errstate(over="ignore"):
        length = scaled_length * safe
    ok = usable & (length > min_length) & (length > 0.0)
    unit = np.zeros_like(vectors)
    np.divide(s, scaled_length[:, None], out=unit, where=ok[:, None])
    return unit, ok


@pytest.mark.parametrize("scale", [1.0, 1e-160, 1e-80, 1e78, 1e150, 1e300])
def test_face_normals_kernel_matches_the_numpy_formula_bit_for_bit(scale):
    from polyshade.normals import face_normals_and_cross

    rng = np.random.default_rng(7)
    vertices = rng.normal(size=(300, 3)) * scale
    triangles = rng.integers(0, 300, (500, 3)).astype(np.int32)
    triangles[:5, 1] = triangles[:5, 0]  # zero-area faces
    unit, cross = face_normals_and_cross(vertices, triangles)
    e1 = vertices[triangles[:, 1]] - vertices[triangles[:, 0]]
    e2 = vertices[triangles[:, 2]] - vertices[triangles[:, 0]]
    with np.errstate(over="ignore", invalid="ignore"):  # 1e300: the products overflow
        expected_cross = np.stack([e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1], e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2],
                                   e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]], axis=1)
    assert np.array_equal(cross, expected_cross, equal_nan=True)  # 1e300: products overflow
    assert np.array_equal(unit, _unit_rows_reference(expected_cross, 0.0)[0])
    assert not unit[:5].any()
    ok = np.any(unit != 0.0, axis=1)
    assert np.allclose(np.linalg.norm(unit[ok], axis=1), 1.0, atol=1e-15)


def test_normalize_rows_special_values_and_per_row_limits():
    from polyshade.normals import _normalize_rows

    vectors = np.array([[np.nan, 1, 2], [np.inf, 0, 0], [0, 0, 0], [1e308, 1e308, 1e308], [-0.0, 3e-320, 0],
                        [1, 2, 3], [1, 2, 3]], float)
    limits = np.array([0, 0, 0, 0, 0, 3.0, 4.0])  # |(1, 2, 3)| = 3.74
    unit, ok = _normalize_rows(vectors, limits)
    expected_unit, expected_ok = _unit_rows_reference(vectors, limits)
    assert np.array_equal(ok, expected_ok) and list(ok) == [False, False, False, True, True, True, False]
    assert np.array_equal(unit, expected_unit)
    assert np.allclose(unit[3], 1 / np.sqrt(3)) and np.array_equal(unit[4], [-0.0, 1.0, 0.0])
