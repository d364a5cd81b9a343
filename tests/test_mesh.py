"""Loading: every shared real mesh against the independent oracle, the trimesh fixes, MeshError cases."""

import logging
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import meshfile_oracle as oracle
from polyshade.errors import MeshError
from polyshade.mesh import Mesh, decode_tristrips, fan_triangulate, load_mesh

SHARED_MESHES = Path(__file__).resolve().parents[1].parent / "shared" / "meshes"

# file -> (triangles per SOURCES.md, closed per SOURCES.md after welding)
SOURCES = {
    "african_head.obj": (2492, False),
    "bunny.ply": (69451, False),
    "capsule.obj": (10200, True),
    "cow.obj": (5804, True),
    "cow.ply": (5804, True),
    "cycloidal.ply": (43368, False),  # 242 non-manifold edges
    "doorman.obj": (9783, False),
    "fandisk.obj": (12946, True),
    "horse.ply": (96966, True),
    "negative_indices.obj": (12, True),
    "stanford-bunny.obj": (69451, False),
    "suzanne.obj": (968, False),
    "turbineblade.ply": (199034, True),
}


def shared(name):
    if not SHARED_MESHES.is_dir():
        pytest.skip(f"../shared/meshes not found: {SHARED_MESHES}")
    return SHARED_MESHES / name


@pytest.fixture(scope="module")
def loaded():
    """Each shared mesh loaded once per module, with its oracle reading: name -> (Mesh, (V, T))."""
    cache = {}

    def get(name):
        if name not in cache:
            path = shared(name)
            cache[name] = (load_mesh(path), oracle.read(path))
        return cache[name]

    return get


# ---- real meshes


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_real_mesh_matches_oracle_corner_by_corner(loaded, name):
    mesh, (ov, ot) = loaded(name)
    assert len(mesh.triangles) == len(ot) == SOURCES[name][0]
    # Same positions at every corner, in the same order: checks fan order and file order exactly.
    np.testing.assert_array_equal(mesh.vertices[mesh.triangles], ov[ot])
    assert oracle.surface_area(mesh.vertices, mesh.triangles) == pytest.approx(oracle.surface_area(ov, ot), rel=1e-12)
    assert mesh.triangles.dtype == np.int32 and mesh.triangles.flags.c_contiguous
    assert mesh.vertices.dtype == np.float64 and mesh.vertices.flags.c_contiguous


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_real_mesh_closedness_as_in_sources(loaded, name):
    mesh, _ = loaded(name)
    assert mesh.closed is SOURCES[name][1]


def test_bounds_cover_only_used_vertices(loaded):
    mesh, (ov, ot) = loaded("stanford-bunny.obj")  # 1,113 unreferenced vertices
    used = ov[np.unique(ot)]
    np.testing.assert_array_equal(mesh.bounds[0], used.min(axis=0))
    np.testing.assert_array_equal(mesh.bounds[1], used.max(axis=0))


def test_signed_volume_sign(loaded):
    assert loaded("turbineblade.ply")[0].signed_volume > 0
    assert loaded("horse.ply")[0].signed_volume < 0  # the horse file is wound inside out
    # bunny.ply was "modified by flipply": the same surface as stanford-bunny.obj, reversed
    assert loaded("bunny.ply")[0].signed_volume == pytest.approx(-loaded("stanford-bunny.obj")[0].signed_volume)


def test_cow_ply_tristrips_decoded(loaded):
    """trimesh reads 0 faces from cow.ply (only `element tristrips`); we decode the strips."""
    import trimesh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tm = trimesh.load(shared("cow.ply"), force="mesh", process=False)
    assert len(getattr(tm, "faces", [])) == 0, "trimesh now reads tristrips: the workaround can be revisited"
    mesh, _ = loaded("cow.ply")
    assert len(mesh.triangles) == 5804 and mesh.closed
    # the same cow as cow.obj (a different export): same triangle count, same closed surface
    assert mesh.signed_volume == pytest.approx(loaded("cow.obj")[0].signed_volume, rel=1e-2)


def test_quads_fan_order_in_file_order(loaded):
    """negative_indices.obj: 6 quads with relative indices -> (0,1,2),(0,2,3) per quad, quad by quad."""
    mesh, _ = loaded("negative_indices.obj")
    p = mesh.vertices[mesh.triangles]
    # first quad: f -8 -4 -2 -6 of 8 vertices = v1 v5 v7 v3 (1-based)
    v = np.array([[1, 1, -1], [1, -1, -1], [1, 1, 1], [1, -1, 1], [-1, 1, -1], [-1, -1, -1], [-1, 1, 1], [-1, -1, 1]], float)
    np.testing.assert_array_equal(p[0], v[[0, 4, 6]])
    np.testing.assert_array_equal(p[1], v[[0, 6, 2]])
    np.testing.assert_array_equal(mesh.file_normals[mesh.triangles[0]], [[0, 1, 0]] * 3)
    assert mesh.signed_volume == pytest.approx(8.0)


def test_cow_obj_ngons(loaded):
    mesh, (ov, ot) = loaded("cow.obj")
    assert len(mesh.triangles) == 5804  # 734 tris + 2519 quads * 2 + 8 pentagons * 3 + 2 hexagons * 4
    assert mesh.file_normals is not None and not np.isnan(mesh.file_normals).any()


def test_horse_ply_file_normals(loaded):
    mesh, _ = loaded("horse.ply")
    assert mesh.file_normals.shape == mesh.vertices.shape
    # stored as the file gives them: VCGLIB wrote unnormalised (area-weighted) normals
    assert np.linalg.norm(mesh.file_normals, axis=1).max() > 2.0
    file_unit = mesh.file_normals / np.linalg.norm(mesh.file_normals, axis=1)[:, None]
    shading = mesh.shading("file")
    np.testing.assert_allclose(np.linalg.norm(shading.normals, axis=1), 1.0)
    # the file's normals follow its (inside-out) winding; oriented outward, both are flipped
    mean = mesh.shading("mean")
    # compared corner by corner: shading vertices are numbered in the order the faces use them
    corner_file = file_unit[mesh.triangles].reshape(-1, 3)
    corner_mean = mean.normals[mean.triangles].reshape(-1, 3)
    assert np.median(np.einsum("ij,ij->i", corner_file, corner_mean)) > 0.9
    outward = mesh.shading("file", orient_outward=True)
    assert np.median(np.einsum("ij,ij->i", outward.normals, mesh.shading("mean", orient_outward=True).normals)) > 0.9


def test_cycloidal_vertex_colours(loaded):
    mesh, _ = loaded("cycloidal.ply")
    assert mesh.vertex_colors.shape == mesh.vertices.shape
    assert mesh.vertex_colors.min() >= 0 and mesh.vertex_colors.max() <= 1
    # uchar / 255 exactly
    assert np.allclose(mesh.vertex_colors * 255, np.round(mesh.vertex_colors * 255))


@pytest.mark.parametrize("name", ["doorman.obj", "capsule.obj"])
def test_materials_do_not_matter_and_nothing_is_logged(name, caplog, recwarn):
    caplog.set_level(logging.DEBUG)
    mesh = load_mesh(shared(name))
    assert len(mesh.triangles) == SOURCES[name][0]
    assert caplog.records == [] and len(recwarn) == 0


def test_capsule_degenerate_pole_triangles_ignored_for_closed(loaded):
    mesh, _ = loaded("capsule.obj")
    w = mesh.position_ids[mesh.triangles]
    degenerate = (w[:, 0] == w[:, 1]) | (w[:, 1] == w[:, 2]) | (w[:, 0] == w[:, 2])
    assert degenerate.sum() == 200 and mesh.closed


# ---- OBJ details (small files written by the tests)


def write(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


def test_obj_relative_indices_per_object(tmp_path):
    """Two objects each using -3 -2 -1: relative to the vertices read so far (trimesh: to the end)."""
    path = write(tmp_path, "two.obj", "o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n"
                                      "o b\nv 0 0 5\nv 1 0 5\nv 0 1 5\nf -3 -2 -1\n")
    mesh = load_mesh(path)
    np.testing.assert_array_equal(mesh.vertices[mesh.triangles][:, :, 2], [[0, 0, 0], [5, 5, 5]])


def test_obj_mixed_polygons_and_groups_keep_file_order(tmp_path):
    path = write(tmp_path, "mixed.obj", "\n".join([
        "mtllib nowhere.mtl", "v 0 0 0", "v 1 0 0", "v 1 1 0", "v 0 1 0", "v 0.5 1.5 0",
        "usemtl red", "g one", "f 1 2 3 4", "usemtl blue", "g two", "f 1 2 3", "usemtl red",
        "f 1 2 3 5 4", "s off", "f 2 3 4"]))
    mesh = load_mesh(path)
    np.testing.assert_array_equal(mesh.triangles, [[0, 1, 2], [0, 2, 3], [0, 1, 2], [0, 1, 2], [0, 2, 4],
                                                   [0, 4, 3], [1, 2, 3]])


def test_obj_vertex_colours_tabs_comments_continuations(tmp_path):
    path = write(tmp_path, "c.obj", "# comment\nv\t0 0 0 1 0 0\nv 1 0 0  0 1 0 # red\r\nv 0 1 \\\n0 0 0 1\n"
                                    "f 1 2 3 # a face\n")
    mesh = load_mesh(path)
    np.testing.assert_array_equal(mesh.vertex_colors, np.eye(3))
    np.testing.assert_array_equal(mesh.vertices, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])


def test_obj_colours_0_to_255(tmp_path):
    mesh = load_mesh(write(tmp_path, "c.obj", "v 0 0 0 255 0 0\nv 1 0 0 0 255 0\nv 0 1 0 0 0 51\nf 1 2 3\n"))
    np.testing.assert_allclose(mesh.vertex_colors, [[1, 0, 0], [0, 1, 0], [0, 0, 0.2]])


def test_obj_split_by_normal_not_by_uv(tmp_path):
    content = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 1\nvn 0 0 1\nvn 0 0 2\n"
               "f 1/1/1 2/1/1 3/2/1\nf 2/2/2 4/1/2 3/1/1\n")
    mesh = load_mesh(write(tmp_path, "s.obj", content))
    # vertex 2 (1-based) appears with vn 1 and vn 2 -> two vertices; vertex 3 always with vn 1 -> one
    assert len(mesh.vertices) == 5
    np.testing.assert_array_equal(mesh.file_normals, [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 2], [0, 0, 2]])
    assert mesh.position_ids[1] == mesh.position_ids[3]


def test_obj_without_normals_keeps_file_vertices(tmp_path):
    mesh = load_mesh(write(tmp_path, "u.obj", "v 9 9 9\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 2/1 3/1 4/1\n"))
    assert len(mesh.vertices) == 4 and mesh.file_normals is None
    np.testing.assert_array_equal(mesh.bounds[1], [1, 1, 0])


def test_obj_corners_partly_without_vn_get_nan_file_normals(tmp_path):
    mesh = load_mesh(write(tmp_path, "p.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2 3//1\n"))
    assert np.isnan(mesh.file_normals[1]).all() and not np.isnan(mesh.file_normals[0]).any()


# ---- PLY details


def ply_bytes(fmt, vertices, faces, extra_vertex=(), colors=None, list_types=("uchar", "int")):
    header = ["ply", f"format {fmt} 1.0", f"element vertex {len(vertices)}",
              "property float x", "property float y", "property float z"]
    if colors is not None:
        header += ["property uchar red", "property uchar green", "property uchar blue"]
    header += [f"element face {len(faces)}", f"property list {list_types[0]} {list_types[1]} vertex_indices",
               "end_header"]
    head = ("\n".join(header) + "\n").encode()
    if fmt == "ascii":
        rows = []
        for i, v in enumerate(vertices):
            rows.append(" ".join(map(str, list(v) + (list(colors[i]) if colors is not None else []))))
        rows += [" ".join(map(str, [len(f)] + list(f))) for f in faces]
        return head + ("\n".join(rows) + "\n").encode()
    e = "<" if fmt == "binary_little_endian" else ">"
    body = b""
    for i, v in enumerate(vertices):
        body += struct.pack(e + "3f", *v)
        if colors is not None:
            body += struct.pack(e + "3B", *colors[i])
    for f in faces:
        body += struct.pack(e + "B" + "i" * len(f), len(f), *f)
    return head + body


SQUARE = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0.5, 1.5, 0)]


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian", "binary_big_endian"])
def test_ply_quads_fan_order_all_encodings(tmp_path, fmt):
    faces = [(0, 1, 2, 3), (1, 2, 3, 4)]
    mesh = load_mesh(write(tmp_path, "q.ply", ply_bytes(fmt, SQUARE, faces, colors=[(255, 0, 51)] * 5)))
    np.testing.assert_array_equal(mesh.triangles, [[0, 1, 2], [0, 2, 3], [1, 2, 3], [1, 3, 4]])
    np.testing.assert_array_equal(mesh.vertices, np.array(SQUARE, dtype=np.float32))
    np.testing.assert_allclose(mesh.vertex_colors, [[1, 0, 0.2]] * 5)


def test_ply_ascii_mixed_polygon_sizes(tmp_path):
    faces = [(0, 1, 2), (0, 2, 3, 4), (1, 2, 3)]
    mesh = load_mesh(write(tmp_path, "m.ply", ply_bytes("ascii", SQUARE, faces)))
    np.testing.assert_array_equal(mesh.triangles, [[0, 1, 2], [0, 2, 3], [0, 3, 4], [1, 2, 3]])


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian"])
def test_ply_binary_mixed_sizes_misread_by_trimesh_are_read(tmp_path, fmt):
    # quad, triangle, pentagon: 17 + 13 + 21 bytes == 3 * 17, so trimesh reads three "quads" silently
    faces = [(0, 1, 2, 3), (0, 1, 2), (0, 1, 2, 3, 4)]
    mesh = load_mesh(write(tmp_path, "m.ply", ply_bytes(fmt, SQUARE, faces)))
    np.testing.assert_array_equal(mesh.triangles, [[0, 1, 2], [0, 2, 3], [0, 1, 2], [0, 1, 2], [0, 2, 3], [0, 3, 4]])
    assert mesh.polygon_sizes == {3: 1, 4: 1, 5: 1}


def test_tristrip_decoding_alternates_winding_and_restarts():
    tris = decode_tristrips(np.array([0, 1, 2, 3, 4, -1, 5, 6, 7, 8]))
    np.testing.assert_array_equal(tris, [[0, 1, 2], [2, 1, 3], [2, 3, 4], [5, 6, 7], [7, 6, 8]])


def test_fan_triangulate():
    np.testing.assert_array_equal(fan_triangulate(np.array([5, 6, 7, 1, 2, 3, 4, 9]), np.array([3, 5])),
                                  [[5, 6, 7], [1, 2, 3], [1, 3, 4], [1, 4, 9]])


@pytest.mark.parametrize("corners", [3, 4, 7])
def test_fan_triangulate_polygons_of_one_size_as_mixed_ones(corners):
    """Polygons all of one size take a shortcut; it must give what the general path gives."""
    indices = np.random.default_rng(corners).integers(0, 50, 10 * corners)
    one_size = fan_triangulate(indices, np.full(10, corners))
    # one more polygon of another size sends the same polygons through the general path
    mixed = fan_triangulate(np.append(indices, [1, 2, 3, 4, 5, 6]), np.append(np.full(10, corners), 6))
    np.testing.assert_array_equal(one_size, mixed[:len(one_size)])
    assert one_size.dtype == np.int64 and one_size.shape == (10 * (corners - 2), 3)


# ---- errors


@pytest.mark.parametrize("name, content, message", [
    ("empty.obj", "", "empty"),
    ("blank.ply", "   \n", "empty"),
    ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    ("garbage.obj", "hello world\nthis is not a mesh\n", "no vertices or faces"),
    ("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "vertex 2 has a NaN"),
    ("inf.obj", "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n", "NaN or infinite"),
    ("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "face 1 refers to vertex 4"),
    ("negrange.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n", "face 1 refers to vertex -3"),
    ("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "index 0"),
    ("vn.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//2\n", "normal 2"),
    ("badnum.obj", "v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n", "malformed vertex"),
    ("badface.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 a\n", "malformed face"),
    ("twoface.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "at least 3"),
    ("short.obj", "v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "vertex 1 has 2 numbers"),
    ("binary.obj", bytes(range(256)) * 4, "no vertices or faces"),
    ("garbage.ply", "ply\nthis is not a header\n", "malformed or truncated PLY"),
    ("notply.ply", "solid cube\n", "not a PLY file"),
])
def test_mesh_errors(tmp_path, name, content, message):
    path = write(tmp_path, name, content)
    with pytest.raises(MeshError, match=message) as info:
        load_mesh(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_error_missing_file(tmp_path):
    with pytest.raises(MeshError, match="no such file"):
        load_mesh(tmp_path / "missing.obj")


def test_error_directory(tmp_path):
    (tmp_path / "dir.obj").mkdir()
    with pytest.raises(MeshError, match="is a directory"):
        load_mesh(tmp_path / "dir.obj")


def test_error_unknown_extension_names_supported(tmp_path):
    path = write(tmp_path, "cloud.xyz", "0 0 0\n")
    with pytest.raises(MeshError, match=r"unknown mesh format '\.xyz'.*\.obj, \.ply"):
        load_mesh(path)


def test_error_truncated_binary_ply(tmp_path):
    data = ply_bytes("binary_little_endian", SQUARE, [(0, 1, 2), (0, 2, 3)])
    path = write(tmp_path, "t.ply", data[:-5])
    with pytest.raises(MeshError, match="truncated"):
        load_mesh(path)


def test_error_ply_index_out_of_range_and_nan(tmp_path):
    with pytest.raises(MeshError, match="refers to vertex index 7"):
        load_mesh(write(tmp_path, "r.ply", ply_bytes("ascii", SQUARE, [(0, 1, 7)])))
    with pytest.raises(MeshError, match="NaN"):
        load_mesh(write(tmp_path, "n.ply", ply_bytes("binary_little_endian", [(0, 0, 0), (1, float("nan"), 0),
                                                                             (0, 1, 0)], [(0, 1, 2)])))


def test_error_ply_without_faces(tmp_path):
    with pytest.raises(MeshError, match="no faces"):
        load_mesh(write(tmp_path, "p.ply", ply_bytes("ascii", SQUARE, [])))


def test_error_unreadable_file(tmp_path):
    import os

    path = write(tmp_path, "locked.obj", "v 0 0 0\n")
    path.chmod(0)
    try:
        if os.access(path, os.R_OK):
            pytest.skip("running as a user who can read any file")
        with pytest.raises(MeshError, match="cannot be read"):
            load_mesh(path)
    finally:
        path.chmod(0o644)


# ---- Mesh object


def test_from_arrays_validates_and_is_immutable():
    mesh = Mesh.from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    assert mesh.path == "<arrays>" and mesh.triangles.dtype == np.int32
    with pytest.raises(AttributeError):
        mesh.vertices = None
    with pytest.raises(ValueError):
        mesh.vertices[0, 0] = 5.0
    with pytest.raises(MeshError, match="<arrays>: triangle 1 refers to vertex index 3"):
        Mesh.from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]])
    with pytest.raises(MeshError, match="no faces"):
        Mesh.from_arrays([[0, 0, 0]], np.zeros((0, 3), int))
    with pytest.raises(MeshError, match="colours"):
        Mesh.from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], vertex_colors=[[2, 0, 0]] * 3)


def test_welding_exact_positions_including_negative_zero():
    mesh = Mesh.from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-0.0, 0, 0], [1, 0, 1e-300]], [[0, 1, 2], [3, 4, 2]])
    np.testing.assert_array_equal(mesh.position_ids, [0, 1, 2, 0, 3])


def _weld_by_sorting(vertices):
    """weld_positions' definition through numpy's lexsort (its implementation before the hash table)."""
    n = len(vertices)
    if n == 0:
        return np.zeros(0, dtype=np.int32)
    bits = np.ascontiguousarray(vertices + 0.0).view(np.uint64)
    order = np.lexsort((bits[:, 2], bits[:, 1], bits[:, 0]))
    sorted_bits = bits[order]
    new_run = np.ones(n, dtype=bool)
    new_run[1:] = np.any(sorted_bits[1:] != sorted_bits[:-1], axis=1)
    run_id = np.cumsum(new_run) - 1
    run_first = np.full(run_id[-1] + 1, n, dtype=np.int64)
    np.minimum.at(run_first, run_id, order)
    rank = np.empty_like(run_first)
    rank[np.argsort(run_first, kind="stable")] = np.arange(len(run_first))
    ids = np.empty(n, dtype=np.int32)
    ids[order] = rank[run_id]
    return ids


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 400), st.integers(1, 50), st.integers(0, 2**32 - 1))
def test_welding_agrees_with_sorting(n, distinct, seed):
    from polyshade.mesh import weld_positions

    rng = np.random.default_rng(seed)
    pool = np.concatenate([rng.normal(size=(distinct, 3)), [[0.0, -0.0, 1.0], [-0.0, 0.0, 1.0], [np.nan, 0, 0],
                                                            [np.inf, -np.inf, 5e-324]]])
    vertices = pool[rng.integers(len(pool), size=n)]
    np.testing.assert_array_equal(weld_positions(vertices), _weld_by_sorting(vertices))


def test_welding_a_grid_is_fast_and_exact():
    # Whole numbers have all-zero low mantissa bits: a weak hash would put them all in one slot.
    import time

    from polyshade.mesh import weld_positions

    g = np.arange(64, dtype=np.float64)
    grid = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)   # 262,144 points
    vertices = np.concatenate([grid, grid[::-1]])
    started = time.perf_counter()
    ids = weld_positions(vertices)
    assert time.perf_counter() - started < 5.0
    np.testing.assert_array_equal(ids[:len(grid)], np.arange(len(grid)))
    np.testing.assert_array_equal(ids[len(grid):], np.arange(len(grid))[::-1])


def test_closed_with_a_vertex_on_every_face():
    # A cone: every side face shares the apex (one vertex of degree n), the base a fan of its own.
    import time

    n = 200_000
    ring = np.arange(n)
    apex, centre = n, n + 1
    sides = np.stack([ring, (ring + 1) % n, np.full(n, apex)], axis=1)
    base = np.stack([(ring + 1) % n, ring, np.full(n, centre)], axis=1)
    angle = 2 * np.pi * ring / n
    vertices = np.concatenate([np.stack([np.cos(angle), np.sin(angle), np.zeros(n)], axis=1), [[0, 0, 1], [0, 0, 0]]])
    started = time.perf_counter()
    assert Mesh.from_arrays(vertices, np.concatenate([sides, base])).closed
    assert not Mesh.from_arrays(vertices, np.concatenate([sides, base[1:]])).closed
    assert time.perf_counter() - started < 5.0


def _closed_by_definition(triangles):
    """is_closed's definition, spelled out: ignoring degenerate faces, no directed edge occurs twice
    and every directed edge's reverse occurs."""
    edges = [(t[i], t[(i + 1) % 3]) for t in triangles if len(set(t)) == 3 for i in range(3)]
    if not edges:
        return False
    counted = {}
    for edge in edges:
        counted[edge] = counted.get(edge, 0) + 1
    return all(n == 1 for n in counted.values()) and all((b, a) in counted for a, b in counted)


@pytest.mark.parametrize("seed", range(6))
def test_closed_agrees_with_its_definition_on_perturbed_meshes(seed):
    from polyshade.primitives import cube, icosphere, torus

    rng = np.random.default_rng(seed)
    for triangles in (icosphere(2)[1], cube()[1], torus(1.0, 0.3, 12, 6)[1]):
        for trial in range(40):
            t = np.array(triangles)
            kind = trial % 6
            if kind == 0:
                t = t[rng.permutation(len(t))[:len(t) - int(rng.integers(0, 2))]]   # maybe a hole
            elif kind == 1:
                i = rng.integers(len(t))
                t[i] = t[i, [0, 2, 1]]                                              # one face flipped
            elif kind == 2:
                t = np.concatenate([t, t[rng.integers(len(t))][None]])              # a face twice
            elif kind == 3:
                t = np.concatenate([t, t[:1, [0, 2, 1]], t[:1]])                    # a fin, both sides
            elif kind == 4:
                t = np.concatenate([t, [[t[0, 0], t[0, 0], t[0, 1]]]])              # a degenerate face
            mesh = Mesh.from_arrays(np.random.default_rng(1).normal(size=(t.max() + 1, 3)), t)
            assert mesh.closed == _closed_by_definition(t.tolist()), (seed, trial)


def test_closed_requires_opposite_directions():
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    good = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]
    assert Mesh.from_arrays(tet, good).closed
    assert Mesh.from_arrays(tet, good).signed_volume == pytest.approx(1 / 6)
    flipped_one = [[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 3, 2]]
    assert not Mesh.from_arrays(tet, flipped_one).closed
    assert not Mesh.from_arrays(tet, good[:3]).closed
    inside_out = [[t[0], t[2], t[1]] for t in good]
    assert Mesh.from_arrays(tet, inside_out).closed
    assert Mesh.from_arrays(tet, inside_out).signed_volume == pytest.approx(-1 / 6)


def test_polygon_sizes_are_the_files_before_triangulation():
    # Counts from SOURCES.md: cow.obj has 734 triangles, 2519 quads, 8 pentagons and 2 hexagons;
    # cow.ply is one triangle strip; negative_indices.obj is 6 quads.
    assert load_mesh(shared("cow.obj")).polygon_sizes == {3: 734, 4: 2519, 5: 8, 6: 2}
    assert load_mesh(shared("cow.ply")).polygon_sizes == {"strips": 1}
    assert load_mesh(shared("negative_indices.obj")).polygon_sizes == {4: 6}
    assert Mesh.from_arrays(np.zeros((3, 3)) + np.eye(3), [[0, 1, 2]]).polygon_sizes == {3: 1}
