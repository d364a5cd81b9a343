"""Near-plane and guard-band clipping, checked against an exact ray-cast of the triangle."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from polyshade.camera import pixel_rays, view_projection
from polyshade.kernels.lighting import EVERY_POINT, illuminate_points, material_color, pack_lighting
from polyshade.mesh import Mesh
from polyshade.pipeline import render_frame
from polyshade.primitives import icosphere
from polyshade.scene import load_scene, resolve_camera

W, H = 160, 120


def _scene(mode="none", perspective_correct=True, eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), near=0.5, **extra):
    return load_scene({"mode": mode, "width": W, "height": H, "cull": "none",
                       "perspective_correct": perspective_correct,
                       "camera": {"eye": list(eye), "target": list(target), "near": near, "far": 100.0}, **extra})


def _raycast_triangle(tri, scene):
    """Exact coverage and z_ndc of one world-space triangle: pixel-centre rays hitting it beyond near."""
    camera = resolve_camera(scene.camera, tri.min(axis=0), tri.max(axis=0))
    dirs = pixel_rays(camera, W, H)
    eye = np.asarray(camera.eye)
    v0, v1, v2 = tri
    e1, e2 = v1 - v0, v2 - v0
    p = np.cross(dirs, e2)
    det = p @ e1
    inv = 1.0 / det
    s = eye - v0
    u = (p @ s) * inv
    q = np.cross(s, e1)
    v = (dirs @ q) * inv
    t = (q @ e2) * inv
    hit_world = eye + dirs * t[..., None]
    forward = np.asarray(camera.target) - eye
    forward /= np.linalg.norm(forward)
    depth_eye = (hit_world - eye) @ forward
    inside = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    covered = inside & (depth_eye >= camera.near) & (depth_eye <= camera.far)
    vp = view_projection(camera, W, H)
    clip = hit_world @ vp[:, :3].T + vp[:, 3]
    z_ndc = clip[..., 2] / clip[..., 3]
    return covered, z_ndc


def _snap_tolerance(values):
    """Allowed deviation from the exact surface: the vertices are snapped to 1/256 pixel (as OpenGL
    implementations do) and interpolation runs over the snapped triangle, so a value may differ by
    its change across a few snap steps. values: (H, W) or (H, W, C) exact values at pixel centres."""
    gy, gx = np.gradient(values, axis=(0, 1))
    return (np.abs(gx) + np.abs(gy)) * (4.0 / 256.0) + 1e-9


def _boundary(mask):
    """Pixels within one pixel of the mask's boundary (where sub-pixel snapping may differ)."""
    grown = mask.copy()
    shrunk = mask.copy()
    for axis in (0, 1):
        for shift in (-1, 1):
            rolled = np.roll(mask, shift, axis=axis)
            grown |= rolled
            shrunk &= rolled
    return grown & ~shrunk


TRIANGLES = {
    # one vertex behind the eye, two in front
    "one_behind": np.array([[-2.0, -1.0, -3.0], [2.0, -1.2, -3.0], [0.3, 1.0, 4.0]]),
    # two vertices behind the eye: the visible part is a small triangle
    "two_behind": np.array([[-1.0, -0.3, 2.0], [1.0, -0.2, 2.0], [0.0, 0.0, -2.0]]),
    # a floor seen at a grazing angle that reaches behind the camera
    "grazing_floor": np.array([[-30.0, -0.05, 30.0], [30.0, -0.05, 30.0], [0.0, -0.05, -60.0]]),
    # far larger than the view: exercises the guard band (screen coordinates ~1e7 px)
    "huge": np.array([[-1e6, -1e6, -5.0], [1e6, -1e6, -5.0], [0.0, 1e6, -5.0]]),
}


@pytest.mark.parametrize("name", sorted(TRIANGLES))
def test_clipped_triangle_renders_what_the_exact_triangle_shows(name):
    tri = TRIANGLES[name]
    mesh = Mesh.from_arrays(tri, np.array([[0, 1, 2]]))
    scene = _scene()
    frame = render_frame(mesh, scene)
    expected, z_ndc = _raycast_triangle(tri, scene)
    assert expected.sum() > 50, "the test triangle should be visible"
    mismatch = frame.coverage ^ expected
    assert not (mismatch & ~_boundary(expected)).any(), f"{mismatch.sum()} pixels differ away from the edges"
    assert mismatch.sum() <= 0.02 * expected.sum() + 4
    both = frame.coverage & expected & ~_boundary(expected)
    assert (np.abs(frame.depth - z_ndc) <= _snap_tolerance(z_ndc))[both].all()


def test_triangle_behind_the_camera_renders_nothing():
    tri = np.array([[-1.0, -1.0, 1.0], [1.0, -1.0, 1.0], [0.0, 1.0, 2.0]])
    frame = render_frame(Mesh.from_arrays(tri, np.array([[0, 1, 2]])), _scene())
    assert not frame.coverage.any()
    assert frame.stats["outside_view"] == 1 and frame.stats["triangles_drawn"] == 0


def test_clipped_pieces_share_edges_without_cracks():
    """Two triangles forming a quad that crosses the near plane: their clipped pieces still tile it."""
    quad = np.array([[-3.0, -1.0, -4.0], [3.0, -1.0, -4.0], [3.0, -1.0, 4.0], [-3.0, -1.0, 4.0]])
    mesh = Mesh.from_arrays(quad, np.array([[0, 1, 2], [0, 2, 3]]))
    frame = render_frame(mesh, _scene(eye=(0.0, 0.0, 0.0), target=(0.0, -0.3, -1.0), near=0.2))
    assert frame.stats["clipped"] == 2
    # Every covered pixel was covered by exactly one piece: no pixel drawn twice ...
    assert frame.stats["samples_covered"] == frame.coverage.sum()
    # ... and no crack: each covered row is one contiguous run.
    for row in frame.coverage:
        cols = np.flatnonzero(row)
        if cols.size:
            assert cols[-1] - cols[0] + 1 == cols.size


def test_camera_inside_a_sphere_sees_it_all_around():
    mesh = Mesh.from_arrays(*icosphere(3, radius=2.0))
    scene = load_scene({"mode": "phong", "width": W, "height": H, "cull": "none",
                        "camera": {"eye": [0.3, -0.2, 0.1], "target": [1.0, 0.5, -3.0], "near": 0.01, "far": 10.0}})
    frame = render_frame(mesh, scene)
    assert frame.coverage.all(), "no crack anywhere when the camera is inside a closed mesh"
    assert np.isfinite(frame.intensity).all()


def test_screen_space_interpolation_stays_linear_across_the_original_triangle():
    """SPEC: with perspective_correct = false values are affine in screen space across the original
    triangle, also where near-plane clipping cut it (a vertex behind the eye projects through it)."""
    tri = TRIANGLES["one_behind"]
    mesh = Mesh.from_arrays(tri, np.array([[0, 1, 2]]))
    scene = _scene(mode="gouraud", perspective_correct=False,
                   lights=[{"type": "point", "position": [0.0, 3.0, -1.0], "color": [1, 1, 1]}],
                   material={"ks": 0.0})
    frame = render_frame(mesh, scene)
    camera = frame.camera
    shading = mesh.shading("mean", None, orient_outward=False)
    material, lights = pack_lighting(scene, np.asarray(camera.eye))
    vertex_rgb = np.empty((3, 3))
    # Gouraud lights the side the camera sees: here the back of the triangle (cull none, two-sided).
    vp = view_projection(camera, W, H)
    clip = np.c_[tri, np.ones(3)] @ vp.T
    facing = np.linalg.det(clip[:, [0, 1, 3]])
    illuminate_points(shading.positions, shading.normals, material_color(material), bool(facing < 0), material,
                      lights, True, EVERY_POINT, vertex_rgb)
    ndc = clip[:, :2] / clip[:, 3:4]              # the behind-eye vertex projects through the eye
    (x0, y0), (x1, y1), (x2, y2) = ndc
    jj, ii = np.mgrid[0:H, 0:W] + 0.5
    px, py = ii / W * 2 - 1, 1 - jj / H * 2
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    l1 = ((px - x0) * (y2 - y0) - (x2 - x0) * (py - y0)) / area
    l2 = ((x1 - x0) * (py - y0) - (px - x0) * (y1 - y0)) / area
    expected = np.stack([1 - l1 - l2, l1, l2], axis=-1) @ vertex_rgb
    covered = frame.coverage & ~_boundary(frame.coverage)
    assert covered.sum() > 100
    tolerance = _snap_tolerance(expected)
    assert (np.abs(frame.intensity - expected) <= tolerance)[covered].all()
    # And perspective-correct interpolation of the same scene differs (the test can tell them apart).
    perspective = render_frame(mesh, scene.with_overrides(perspective_correct=True))
    assert (np.abs(perspective.intensity - expected) > 10 * tolerance)[covered].mean() > 0.5


@settings(deadline=None, max_examples=60)
@given(seed=st.integers(0, 2 ** 32 - 1), n_faces=st.integers(1, 80), n_chunks=st.integers(1, 5),
       threads=st.sampled_from([1, 2, 3]))
def test_the_draw_list_is_the_serial_file_order_list_for_any_split(seed, n_faces, n_chunks, threads):
    """build_draw_list writes its chunks in parallel at offsets known beforehand: the list must be
    the one a serial walk in file order writes, for any number of chunks and threads, each drawn
    face's corners in the edge walker's order."""
    from polyshade import workers
    from polyshade.kernels import clip as clip_kernels

    rng = np.random.default_rng(seed)
    n_vertices, height = 50, 37
    triangles = rng.integers(0, n_vertices, (n_faces, 3)).astype(np.int32)
    # Few distinct heights, so that many faces have corners at the same y (ties keep corner order).
    fixed = rng.integers(0, 4, (n_vertices, 2)).astype(np.int64) * 256
    status = rng.choice([clip_kernels.ST_DRAW, clip_kernels.ST_CLIP, clip_kernels.ST_BACK, clip_kernels.ST_OUTSIDE],
                        n_faces).astype(np.int8)
    facing = rng.choice([-1, 1], n_faces).astype(np.int8)
    face_rows = np.sort(rng.integers(0, height, (n_faces, 2)), axis=1).astype(np.int32)
    n_clip = int((status == clip_kernels.ST_CLIP).sum())
    piece_count = rng.integers(0, 4, n_clip).astype(np.int64)
    pieces = rng.integers(0, 9, (int(piece_count.sum()), 3)).astype(np.int64)
    chunk_counts = np.zeros((n_chunks, clip_kernels.COUNT_STRIDE), np.int64)
    for c in range(n_chunks):
        for f in range(c * n_faces // n_chunks, (c + 1) * n_faces // n_chunks):
            chunk_counts[c, status[f]] += 1
    expected_tris, expected_face, expected_rows, used = [], [], [], np.zeros(n_vertices, np.uint8)
    piece, clipped = 0, 0
    for f in range(n_faces):
        if status[f] == clip_kernels.ST_DRAW:
            # Its corners sorted by y, ties in corner order (as the edge walker sorts them).
            by_y = sorted(range(3), key=lambda corner: (fixed[triangles[f, corner], 1], corner))
            rows = [([triangles[f, corner] for corner in by_y], list(face_rows[f]))]
        elif status[f] == clip_kernels.ST_CLIP:
            rows = [(list(pieces[p] + n_vertices), [0, height]) for p in range(piece, piece + piece_count[clipped])]
            piece += piece_count[clipped]
            clipped += 1
        else:
            continue
        used[triangles[f]] = 1
        for tri, face_row in rows:
            expected_tris.append(tri), expected_face.append(f), expected_rows.append(face_row)
    n_draw = len(expected_tris)
    draw_tris = np.full((n_draw, 3), -7, np.int32)
    draw_face = np.full(n_draw, -7, np.int32)
    draw_facing = np.zeros(n_draw, np.int8)
    draw_rows = np.full((n_draw, 2), -7, np.int32)
    used_vertices = np.full(n_vertices, 9, np.uint8)
    min_faces, clip_kernels.MIN_FACES_PER_PART = clip_kernels.MIN_FACES_PER_PART, 1  # a part for every chunk
    try:
        with workers.threads(threads):
            n_back = clip_kernels.build_draw_list(triangles, fixed, status, facing, face_rows, height, piece_count,
                                                  pieces, n_vertices, chunk_counts, draw_tris, draw_face, draw_facing,
                                                  draw_rows, used_vertices)
    finally:
        clip_kernels.MIN_FACES_PER_PART = min_faces
    assert draw_tris.tolist() == [[int(v) for v in t] for t in expected_tris]
    assert draw_face.tolist() == expected_face
    assert draw_facing.tolist() == [int(facing[f]) for f in expected_face]
    assert draw_rows.tolist() == [[int(v) for v in r] for r in expected_rows]
    assert np.array_equal(used_vertices, used)
    assert n_back == int(sum(facing[f] < 0 for f in expected_face))


@settings(deadline=None, max_examples=60)
@given(seed=st.integers(0, 2 ** 32 - 1), n_faces=st.integers(1, 120), n_chunks=st.integers(1, 5),
       threads=st.sampled_from([1, 2, 3]), cull_back=st.booleans())
def test_classify_emits_the_draw_list_that_build_draw_list_writes(seed, n_faces, n_chunks, threads, cull_back):
    """In a frame that clips nothing, classify_triangles writes the draw list itself: it must be
    build_draw_list's list (entries, used vertices, back-face count) for any split into chunks and
    parts, with the same per-chunk counts, extents and row work."""
    from polyshade import workers
    from polyshade.kernels import clip as ck

    rng = np.random.default_rng(seed)
    width, height, k = 64, 48, 40
    # Vertices between the near and far planes, some beyond the image's sides (faces outside the
    # view, partly outside, or covering no pixel centre), none in front of the near plane.
    vertices = np.column_stack([rng.uniform(-1.6, 1.6, k), rng.uniform(-1.2, 1.2, k), rng.uniform(-4.0, -1.0, k)])
    if seed % 4 == 0:  # some tiny faces: edge-on or no pixel
        vertices[k // 2:] = vertices[:k - k // 2] + rng.normal(0.0, 0.003, (k - k // 2, 3))
    triangles = rng.integers(0, k, (n_faces, 3)).astype(np.int32)
    scene = load_scene({"mode": "none", "width": width, "height": height,
                        "camera": {"eye": [0, 0, 0], "target": [0, 0, -1], "near": 0.5, "far": 100.0}})
    camera = resolve_camera(scene.camera, vertices.min(axis=0), vertices.max(axis=0))
    vp = view_projection(camera, width, height)
    gx, gy = ck.guard_factors(width, height)
    positions, screen = np.ascontiguousarray(vertices), np.empty((k, 4))
    fixed, outcode = np.empty((k, 2), np.int64), np.empty(k, np.uint8)
    codes = ck.project_vertices(positions, vp, width, height, gx, gy, screen, fixed, outcode)
    assert codes == int(np.bitwise_or.reduce(outcode)) and not codes & (ck.OUT_NEAR | ck.OUT_GUARD)
    shift = ck.row_bin_shift(height)

    def classify(draw_list, used):
        status, facing = np.full(n_faces, 9, np.int8), np.full(n_faces, 9, np.int8)
        face_rows = np.full((n_faces, 2), -9, np.int32)
        counts = np.full((n_chunks, ck.COUNT_STRIDE), -9, np.int64)
        extent, row_work = np.full((n_chunks, ck.COUNT_STRIDE), np.nan), np.full((n_chunks, ck.ROW_BINS), np.nan)
        result = ck.classify_triangles(positions, vp, screen, fixed, outcode, triangles, cull_back, width, height,
                                       n_chunks, status, facing, face_rows, counts, extent, 20.0, shift, row_work,
                                       draw_list, used)
        return result, status, facing, face_rows, counts, extent, row_work

    _, status, facing, face_rows, counts, extent, row_work = classify(None, None)
    assert not (status == ck.ST_CLIP).any()
    n_draw = int(counts[:, ck.ST_DRAW].sum())
    expected = (np.empty((n_draw, 3), np.int32), np.empty(n_draw, np.int32), np.empty(n_draw, np.int8),
                np.empty((n_draw, 2), np.int32))
    expected_used = np.full(k, 9, np.uint8)
    expected_back = ck.build_draw_list(triangles, fixed, status, facing, face_rows, height, np.zeros(0, np.int64),
                                       np.zeros((0, 3), np.int64), k, counts, *expected, expected_used)
    draw_list = (np.full((n_faces, 3), -7, np.int32), np.full(n_faces, -7, np.int32), np.zeros(n_faces, np.int8),
                 np.full((n_faces, 2), -7, np.int32))
    used = np.zeros(k, np.uint8)
    min_faces, ck.MIN_FACES_PER_PART = ck.MIN_FACES_PER_PART, 1  # a part for every chunk
    try:
        with workers.threads(threads):
            emitted, *outputs = classify(draw_list, used)
    finally:
        ck.MIN_FACES_PER_PART = min_faces
    assert emitted == (n_draw, expected_back)
    for got, want in zip(draw_list, expected):
        assert np.array_equal(got[:n_draw], want)
    assert np.array_equal(used, expected_used)
    # The per-chunk outputs are the same; status, facing and face_rows are left as they were.
    for got, want in zip(outputs[3:], (counts, extent, row_work)):
        assert np.array_equal(got, want, equal_nan=True)
    assert (outputs[0] == 9).all() and (outputs[1] == 9).all() and (outputs[2] == -9).all()


@pytest.mark.parametrize("height", [1080, 37, 150])
def test_classify_row_work_is_each_drawn_face_in_its_rows(height):
    """chunk_row_work holds each drawn face's area plus the set-up weight, spread over the row
    bins its rows reach: summed, exactly the drawn faces' work; no bin outside their rows."""
    from polyshade.kernels import clip as ck
    from polyshade.kernels.edgewalk import SUBPIXEL

    width = 2 * height
    vertices, triangles = icosphere(4)
    vertices = vertices + [0.2, 0.35, 0.0]
    scene = load_scene({"mode": "none", "width": width, "height": height, "camera": {"eye": [0, 0, 3]}})
    camera = resolve_camera(scene.camera, vertices.min(axis=0), vertices.max(axis=0))
    vp = view_projection(camera, width, height)
    k, m = vertices.shape[0], triangles.shape[0]
    positions, screen = np.ascontiguousarray(vertices, np.float64), np.empty((k, 4))
    fixed, outcode = np.empty((k, 2), np.int64), np.empty(k, np.uint8)
    gx, gy = ck.guard_factors(width, height)
    ck.project_vertices(positions, vp, width, height, gx, gy, screen, fixed, outcode)
    status, facing, face_rows = np.empty(m, np.int8), np.empty(m, np.int8), np.empty((m, 2), np.int32)
    n_chunks = 5
    counts, extent = np.empty((n_chunks, ck.COUNT_STRIDE), np.int64), np.empty((n_chunks, ck.COUNT_STRIDE))
    row_work = np.full((n_chunks, ck.ROW_BINS), np.nan)
    shift = ck.row_bin_shift(height)
    assert -(-height // (1 << shift)) <= ck.ROW_BINS and (shift == 0 or -(-height // (1 << (shift - 1))) > ck.ROW_BINS)
    ck.classify_triangles(positions, vp, screen, fixed, outcode, triangles.astype(np.int32), True, width, height,
                          n_chunks, status, facing, face_rows, counts, extent, 20.0, shift, row_work)
    drawn = status == ck.ST_DRAW
    assert drawn.sum() > 100
    total = row_work.sum(axis=0)
    assert np.isclose(total.sum(), extent[:, ck.EXTENT_AREA].sum() + 20.0 * drawn.sum(), rtol=1e-12)
    reached = np.zeros(ck.ROW_BINS, bool)
    for row0, row1 in face_rows[drawn]:
        reached[row0 >> shift:((row1 - 1) >> shift) + 1] = True
    assert (total[~reached] == 0).all() and (total[reached] > 0).all()
