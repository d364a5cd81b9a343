"""render() end to end: the public API's outputs, determinism, and every real mesh in every mode."""
from pathlib import Path

import numpy as np
import pytest

import polyshade
from polyshade.mesh import Mesh, load_mesh
from polyshade.pipeline import render, render_frame
from polyshade.primitives import cube, icosphere
from polyshade.scene import load_scene

SHARED_MESHES = Path(__file__).resolve().parents[1].parent / "shared" / "meshes"
MODES = ("none", "flat", "gouraud", "phong")


def _scene(mode="phong", size=(96, 72), **extra):
    return load_scene({"mode": mode, "width": size[0], "height": size[1], **extra})


@pytest.fixture(scope="module")
def sphere():
    return Mesh.from_arrays(*icosphere(3))


def test_public_api_round_trip(tmp_path, sphere):
    scene = polyshade.load_scene({"mode": "gouraud", "width": 64, "height": 48})
    image = polyshade.render(sphere, scene)
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    polyshade.write_image(tmp_path / "x.png", image)
    assert (tmp_path / "x.png").stat().st_size > 0


def test_output_variants(sphere):
    scene = _scene()
    rgb = render(sphere, scene)
    rgba = render(sphere, scene, alpha=True)
    floats = render(sphere, scene, float_output=True)
    assert rgba.shape == rgb.shape[:2] + (4,) and np.array_equal(rgba[..., :3], rgb)
    assert set(np.unique(rgba[..., 3])) == {0, 255}
    assert floats.dtype == np.float64 and floats.shape == rgb.shape
    assert np.array_equal(np.floor(np.clip(floats, 0, 1) * 255 + 0.5).astype(np.uint8), rgb)


@pytest.mark.parametrize("mode", MODES)
def test_thread_count_does_not_change_a_bit(sphere, mode, every_part_split):
    scene = _scene(mode, size=(160, 120), cull="none")
    one = render_frame(sphere, scene, threads=1)
    two = render_frame(sphere, scene, threads=2)
    assert two.stats["raster_parts"] == 2
    assert np.array_equal(one.intensity, two.intensity)
    assert np.array_equal(one.depth, two.depth)
    again = render_frame(sphere, scene)
    assert np.array_equal(one.intensity, again.intensity)


def test_closed_mesh_is_culled_and_open_mesh_is_two_sided():
    closed = render_frame(Mesh.from_arrays(*icosphere(2)), _scene())
    assert closed.stats["back_face_culled"] > 0
    vertices, triangles = icosphere(2)
    upper = triangles[vertices[triangles].mean(axis=1)[:, 1] > 0.2]  # a cap: open
    frame = render_frame(Mesh.from_arrays(vertices, upper), _scene(camera={"eye": [0, 3, 0.5]}))
    assert frame.stats["back_face_culled"] == 0


def test_two_sided_lighting_lights_the_inside_of_an_open_mesh():
    vertices, triangles = icosphere(3)
    bowl = triangles[vertices[triangles].mean(axis=1)[:, 1] < 0.0]   # lower half: looking into it
    mesh = Mesh.from_arrays(vertices, bowl)
    scene = _scene("phong", camera={"eye": [0, 2.5, 1.0]}, lights=[{"type": "directional", "direction": [0, 1, 0]}])
    frame = render_frame(mesh, scene)
    inside = frame.coverage & (frame.intensity.max(axis=-1) > 0.3)
    # The inner surface faces up towards the light only with its normal flipped.
    assert inside.sum() > 0.3 * frame.coverage.sum()


def test_constant_normals_make_phong_equal_flat():
    # A single flat quad: every vertex normal equals the face normal, so Phong reduces to the
    # model evaluated at each pixel's position; with a directional light and ks = 0, that is flat.
    quad = Mesh.from_arrays(np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float),
                            np.array([[0, 1, 2], [0, 2, 3]]))
    scene = _scene(camera={"eye": [0, 0, 3]}, material={"ks": 0.0})
    phong = render_frame(quad, scene)
    flat = render_frame(quad, scene.with_overrides(mode="flat"))
    assert np.array_equal(phong.coverage, flat.coverage)
    assert np.abs(phong.intensity - flat.intensity).max() < 1e-12


def test_crease_angle_keeps_the_cube_sharp():
    mesh = Mesh.from_arrays(*cube())
    # ks = 0: without specular (which varies with the local viewer) a sharp face is flat-shaded.
    scene = _scene("gouraud", size=(128, 128), camera={"eye": [2.5, 2.0, 3.0]}, material={"ks": 0.0})
    smooth = render_frame(mesh, scene)
    sharp = render_frame(mesh, scene.with_overrides(crease_angle=30.0))
    flat = render_frame(mesh, scene.with_overrides(mode="flat"))
    assert np.abs(sharp.intensity - flat.intensity)[sharp.coverage].max() < 1e-9
    assert np.abs(smooth.intensity - flat.intensity)[smooth.coverage].max() > 0.05


def test_empty_view_renders_background():
    frame = render_frame(Mesh.from_arrays(*icosphere(1)), _scene(camera={"eye": [0, 0, 3], "target": [0, 0, 10]},
                                                                   background=[0.1, 0.2, 0.3]))
    assert not frame.coverage.any()
    assert np.allclose(frame.intensity, [0.1, 0.2, 0.3])


def _shared_mesh_files():
    if not SHARED_MESHES.is_dir():
        return []
    return sorted(p.name for p in SHARED_MESHES.iterdir() if p.suffix in (".obj", ".ply"))


@pytest.fixture(scope="module")
def shared_meshes():
    if not SHARED_MESHES.is_dir():
        pytest.skip(f"{SHARED_MESHES} not found: the real test meshes live in ../shared/meshes")
    return {}


@pytest.mark.parametrize("name", _shared_mesh_files() or ["(none)"])
def test_every_shared_mesh_renders_in_every_mode(shared_meshes, name):
    mesh = load_mesh(SHARED_MESHES / name)
    normals = ["mean", "file"] if mesh.file_normals is not None else ["mean"]
    for mode in MODES:
        for method in normals:
            frame = render_frame(mesh, _scene(mode, size=(80, 60), normals=method))
            assert np.isfinite(frame.intensity).all(), (name, mode, method)
            # Auto-framing puts the whole mesh in view: a good share of the image is covered.
            assert frame.coverage.mean() > 0.05, (name, mode, method)


@pytest.mark.parametrize("mode", MODES)
def test_vertex_colours_replace_the_material_colour(mode):
    vertices, triangles = icosphere(3)
    material_like = np.tile([0.9, 0.5, 0.2], (len(vertices), 1))
    red = np.tile([1.0, 0.0, 0.0], (len(vertices), 1))
    scene = _scene(mode, material={"ks": 0.0})
    plain = render_frame(Mesh.from_arrays(vertices, triangles), scene)
    same = render_frame(Mesh.from_arrays(vertices, triangles, vertex_colors=material_like),
                        scene.with_overrides(vertex_colors=True))
    assert np.abs(plain.intensity - same.intensity).max() < 1e-12
    reds = render_frame(Mesh.from_arrays(vertices, triangles, vertex_colors=red), scene.with_overrides(vertex_colors=True))
    covered = reds.coverage
    assert (reds.intensity[covered][:, 1:] == 0.0).all() and (reds.intensity[covered][:, 0] > 0.0).all()


def test_vertex_colours_are_interpolated_across_a_face():
    quad = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    colors = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], float)
    mesh = Mesh.from_arrays(quad, np.array([[0, 1, 2], [0, 2, 3]]), vertex_colors=colors)
    frame = render_frame(mesh, _scene("none", size=(64, 64), vertex_colors=True, camera={"eye": [0, 0, 2.5]}))
    rows, cols = np.nonzero(frame.coverage)
    bottom_left = frame.intensity[rows.max(), cols.min()]
    top_right = frame.intensity[rows.min(), cols.max()]
    assert bottom_left[0] > 0.9 and top_right[2] > 0.9


def test_vertex_colours_need_a_mesh_that_has_them(sphere):
    with pytest.raises(polyshade.MeshError, match="no vertex colours"):
        render_frame(sphere, _scene(vertex_colors=True))


@pytest.mark.parametrize("mode", MODES)
def test_normal_output(sphere, mode):
    frame = render_frame(sphere, _scene(mode, size=(81, 81), camera={"eye": [0, 0, 3]}), aovs=("normal",))
    n = frame.normal
    lengths = np.linalg.norm(n, axis=-1)
    assert np.allclose(lengths[frame.coverage], 1.0) and (n[~frame.coverage] == 0).all()
    assert n[40, 40, 2] > 0.99                      # the centre of the sphere faces the camera
    assert n[40, 20, 0] < -0.3 and n[20, 40, 1] > 0.3   # left of centre points left, above points up
    # The normal output does not change the image.
    plain = render_frame(sphere, _scene(mode, size=(81, 81), camera={"eye": [0, 0, 3]}))
    assert np.array_equal(plain.intensity, frame.intensity)


def test_flat_normal_output_is_the_face_normal(sphere):
    frame = render_frame(sphere, _scene("flat", size=(81, 81), camera={"eye": [0, 0, 3]}), aovs=("normal",))
    covered_normals = frame.normal[frame.coverage]
    # A flat-shaded icosphere-3 shows at most its visible faces' normals: few distinct values.
    assert len(np.unique(np.round(covered_normals, 9), axis=0)) <= sphere.triangles.shape[0] // 2


def test_unknown_output_is_rejected(sphere):
    with pytest.raises(polyshade.SceneError, match="unknown output"):
        render_frame(sphere, _scene(), aovs=("albedo",))


def test_wireframe_shows_visible_edges_and_hides_hidden_ones():
    # A front quad (z = 0) split along one diagonal, hiding a back quad (z = -1) split along the other.
    front = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
    back = [[-0.8, -0.8, -1], [0.8, -0.8, -1], [0.8, 0.8, -1], [-0.8, 0.8, -1]]
    mesh = Mesh.from_arrays(np.array(front + back, float),
                            np.array([[0, 1, 2], [0, 2, 3], [4, 5, 7], [5, 6, 7]]))
    green = (0.0, 1.0, 0.0)
    scene = _scene("none", size=(101, 101), camera={"eye": [0, 0, 3]}, material={"color": [1.0, 0.0, 0.0]},
                   wireframe=True, wireframe_color=list(green))
    frame = render_frame(mesh, scene)
    lines = np.all(frame.intensity == green, axis=-1)
    plain = render_frame(mesh, scene.with_overrides(wireframe=False))
    assert np.array_equal(frame.coverage, plain.coverage)     # the overlay does not change coverage
    rows, cols = np.nonzero(frame.coverage)
    r0, r1, c0 = rows.min(), rows.max(), cols.min()
    size = r1 - r0
    near = lambda r, c: lines[r - 1:r + 2, c - 1:c + 2].any()  # noqa: E731
    ks = range(size // 8, size - size // 8)
    # The front diagonal (bottom-left to top-right in the image) is drawn ...
    assert all(near(r1 - k, c0 + k) for k in ks)
    # ... the back quad's diagonal (top-left to bottom-right), hidden behind the front one, is not
    # (away from the centre, where the two diagonals cross).
    hidden = [k for k in ks if abs(k - size // 2) > 3]
    assert not any(lines[r0 + k, c0 + k] for k in hidden)
    # The silhouette is drawn, within a pixel of the outermost covered pixels of the middle row.
    row = (r0 + r1) // 2
    middle = np.flatnonzero(frame.coverage[row])
    assert near(row, middle[0]) and near(row, middle[-1])


# Two lights and full ambient: intensities above 1 (the highlight saturates), which the 8-bit
# paths clamp where they quantise (flat: once a face, in its colour table).
_SATURATING = {"ambient": [1.0, 1.0, 1.0],
               "lights": [{"type": "directional", "direction": [0.3, 0.4, 1.0], "color": [1.0, 1.0, 1.0]},
                          {"type": "point", "position": [0.5, 0.5, 2.0], "color": [1.0, 0.9, 0.8]}]}


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("extra", [{}, {"wireframe": True, "wireframe_color": [0.2, 0.9, 0.4]},
                                   {"cull": "none", "background": [0.1, 0.2, 0.3]}, _SATURATING])
def test_uint8_framebuffer_equals_quantised_intensity(sphere, mode, extra):
    from polyshade.image import quantize

    scene = _scene(mode, size=(97, 61), **extra)
    floats = render_frame(sphere, scene)
    direct = render_frame(sphere, scene, output="uint8")
    assert direct.intensity is None and direct.image.dtype == np.uint8
    assert np.array_equal(direct.image, quantize(floats.intensity))
    assert np.array_equal(direct.coverage, floats.coverage)
    if extra is _SATURATING and mode != "none":
        assert (direct.image == 255).any()  # the case this scene is here for


def test_threads_apply_to_one_frame_only(sphere):
    from polyshade import workers

    before = workers.current_threads()
    frame = render_frame(sphere, _scene(), threads=1)
    assert frame.stats["threads"] == 1
    assert workers.current_threads() == before
    assert render_frame(sphere, _scene()).stats["threads"] == before


def test_every_triangle_is_accounted_for_once(sphere):
    """--stats: the triangle categories partition the input, and what is drawn is what was not dropped."""
    floor = Mesh.from_arrays(np.array([[-5.0, -0.5, -10.0], [5.0, -0.5, -10.0], [5.0, -0.5, 10.0], [-5.0, -0.5, 10.0]]),
                             np.array([[0, 2, 1], [0, 3, 2]]))   # runs under and behind the eye: clipped
    cases = ((sphere, _scene("gouraud")), (floor, _scene("flat", camera={"eye": [0, 0, 0], "target": [0, 0, -1]})))
    for mesh, scene in cases:
        st = render_frame(mesh, scene).stats
        dropped = st["outside_view"] + st["back_face_culled"] + st["edge_on"] + st["no_pixel"]
        drawn_faces = st["triangles_in"] - dropped - st["clipped"]
        assert drawn_faces >= 0
        assert st["triangles_drawn"] == drawn_faces + st["clip_pieces"]
    assert st["clipped"] > 0 and st["clip_pieces"] > 0 and st["pixels_covered"] > 0


def test_a_triangle_the_snapping_collapses_is_edge_on_and_draws_nothing():
    # Three distinct points closer together than 1/512 px on screen: one sub-pixel grid point.
    eps = 1e-6
    vertices = np.array([[0.0, 0.0, 0.0], [eps, 0.0, 0.0], [0.0, eps, 0.0],
                         [-1, -1, -0.5], [1, -1, -0.5], [0, 1, -0.5]])
    triangles = np.array([[0, 1, 2], [3, 4, 5]])
    frame = render_frame(Mesh.from_arrays(vertices, triangles), _scene("flat", camera={"eye": [0, 0, 3]}))
    assert frame.stats["edge_on"] == 1 and frame.stats["triangles_drawn"] == 1
    assert frame.coverage.sum() > 0


def test_a_later_frame_leaves_an_earlier_frames_arrays_alone(sphere):
    """Intermediate buffers are reused between frames; what a Frame holds is its own."""
    first = render_frame(sphere, _scene("phong"), aovs=("normal",))
    kept = {name: getattr(first, name).copy() for name in ("intensity", "coverage", "depth", "normal")}
    render_frame(sphere, _scene("phong", camera={"eye": [1.0, 2.0, 2.5]}), aovs=("normal",))
    render_frame(sphere, _scene("gouraud", camera={"eye": [-2.0, 0.5, 2.5]}), output="uint8")
    for name, value in kept.items():
        assert np.array_equal(getattr(first, name), value), name



@pytest.mark.parametrize("order, expected", [("back_to_front", True), ("front_to_back", False)])
def test_visibility_pass_is_chosen_for_overdraw_drawn_back_to_front(order, expected):
    """The pass pays when nearer layers come later (each overwrites), not when the depth test
    already rejects them; either way the image is the same."""
    zs = np.linspace(-1.5, 0.0, 8)          # z = 0 is the nearest layer
    if order == "front_to_back":
        zs = zs[::-1]
    vertices = np.concatenate([[[-1, -1, z], [1, -1, z], [1, 1, z], [-1, 1, z]] for z in zs]).astype(float)
    triangles = np.concatenate([[[4 * k, 4 * k + 1, 4 * k + 2], [4 * k, 4 * k + 2, 4 * k + 3]] for k in range(8)])
    mesh = Mesh.from_arrays(vertices, triangles)   # squares facing the eye on +z, overlapping on screen
    frame = render_frame(mesh, _scene("phong"), output="uint8")
    assert frame.stats["depth_complexity_estimate"] > 2.5
    assert frame.stats["visibility_pass"] is expected
    for threads in (1, 2):
        assert render_frame(mesh, _scene("phong"), threads=threads).stats["visibility_pass"] is expected


def test_overdraw_uses_cache_sized_bands_with_the_same_image(monkeypatch):
    import polyshade.pipeline as pipeline

    # 12 full-screen quads stacked back to front: depth complexity 12.
    quads = []
    for k in range(12):
        z = -1.0 + 0.1 * k
        quads.append([[-3, -3, z], [3, -3, z], [3, 3, z], [-3, 3, z]])
    vertices = np.array(quads, float).reshape(-1, 3)
    triangles = np.array([[4 * k, 4 * k + 1, 4 * k + 2] for k in range(12)] +
                         [[4 * k, 4 * k + 2, 4 * k + 3] for k in range(12)])
    mesh = Mesh.from_arrays(vertices, triangles)
    scene = load_scene({"mode": "gouraud", "width": 1024, "height": 768, "cull": "none",
                        "camera": {"eye": [0, 0, 3], "target": [0, 0, 0]}})
    banded = render_frame(mesh, scene, threads=2)
    assert banded.stats["depth_complexity_estimate"] > 10
    assert banded.stats["raster_bands"] > 2
    monkeypatch.setattr(pipeline, "_cache_bands", lambda *args: 1)
    plain = render_frame(mesh, scene, threads=2)
    assert plain.stats["raster_bands"] <= 2
    assert np.array_equal(banded.intensity, plain.intensity) and np.array_equal(banded.depth, plain.depth)


@pytest.mark.parametrize("extra", [{"perspective_correct": False}, {"camera": {"eye": [0.2, 0.1, 1.05], "near": 0.05}},
                                   {"cull": "none", "camera": {"eye": [0.0, 0.0, 0.5]}}, {"background": [1.0, 0.5, 0.0]}],
                         ids=["screen-space", "near-clipped", "inside", "background"])
@pytest.mark.parametrize("visibility", ["never", "always"])
@pytest.mark.parametrize("threads", [1, 3])
def test_gouraud_written_straight_to_8_bits_equals_the_float_path(sphere, monkeypatch, extra, visibility, threads):
    # Gouraud into uint8 skips the G-buffer and the shade stage: the edge walker writes the pixels.
    import polyshade.pipeline as pipeline
    from polyshade.image import quantize

    monkeypatch.setattr(pipeline, "VISIBILITY_PASS", visibility)
    scene = _scene("gouraud", size=(131, 87), **extra)
    floats = render_frame(sphere, scene, threads=threads)
    direct = render_frame(sphere, scene, output="uint8", threads=threads)
    assert floats.coverage.any()
    assert np.array_equal(direct.image, quantize(floats.intensity))
    assert np.array_equal(direct.depth, floats.depth)
    assert np.array_equal(direct.coverage, floats.coverage)  # from depth, or from ids with the visibility pass


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("extra", [{}, {"camera": {"eye": [0.2, 0.1, 1.05], "near": 0.05}},
                                   {"cull": "none", "camera": {"eye": [0.0, 0.0, 0.5]}},
                                   {"background": [1.0, 0.5, 0.0]}, {"wireframe": True}],
                         ids=["plain", "near-clipped", "inside", "background", "wireframe"])
@pytest.mark.parametrize("visibility", ["never", "always"])
def test_a_frame_that_keeps_no_depth_has_the_same_pixels(sphere, monkeypatch, every_part_split, mode, extra,
                                                         visibility):
    # keep_depth=False: Phong, direct Gouraud, none and flat keep depth (and ids) a band at a time
    # (their own bands, not the frame's rows), the other paths an internal frame buffer; the image
    # and every count but the band count are the same, and depth and coverage are not handed out.
    import polyshade.pipeline as pipeline
    from polyshade.kernels import bands

    monkeypatch.setattr(pipeline, "VISIBILITY_PASS", visibility)
    monkeypatch.setattr(bands, "BAND_BYTES", 131 * 12 * 5)  # bands of 5 rows: many of them at this size
    monkeypatch.setattr(pipeline, "BANDED_DIRECT_PIXELS_PER_TRIANGLE", 0)  # in bands whatever the triangles
    scene = _scene(mode, size=(131, 87), **extra)
    for threads in (1, 3):
        for output in ("uint8", "float"):
            kept = render_frame(sphere, scene, output=output, threads=threads)
            lean = render_frame(sphere, scene, output=output, threads=threads, keep_depth=False)
            assert np.array_equal(lean.image, kept.image) and np.array_equal(lean.intensity, kept.intensity)
            assert lean.depth is None and lean.coverage is None and kept.coverage.any()
            skip = {"seconds", "raster_bands", "raster_parts"}
            assert {k: v for k, v in lean.stats.items() if k not in skip} == {
                k: v for k, v in kept.stats.items() if k not in skip}
            # Banded: Phong always; Gouraud into 8 bits, none and flat when nothing reads the frame's depth.
            if not extra.get("wireframe") and (mode != "gouraud" or output == "uint8"):
                assert lean.stats["raster_bands"] >= 87 // 5
    kept = render_frame(sphere, scene, output="uint8")
    assert np.array_equal(render(sphere, scene), kept.image)  # render() keeps no depth without alpha
    assert np.array_equal(render(sphere, scene, alpha=True)[..., 3] > 0, kept.coverage)


@pytest.mark.parametrize("mode", ["none", "flat", "gouraud", "phong"])
@pytest.mark.parametrize("visibility", ["never", "always"])
@pytest.mark.parametrize("output", ["float", "uint8"])
def test_the_counted_coverage_is_the_covered_pixels(mode, visibility, output, monkeypatch, every_part_split):
    # The edge walker counts a pixel when a triangle first sets its depth, in every sweep that writes
    # depth (Gouraud's direct RGB, Phong's six channels, the general loop, the visibility pass), and
    # the frame's coverage is made from depth on first use. 8 layers drawn back to front overwrite
    # every pixel several times; the eye inside the sphere clips it.
    import polyshade.pipeline as pipeline
    from polyshade.primitives import icosphere

    monkeypatch.setattr(pipeline, "VISIBILITY_PASS", visibility)
    zs = np.linspace(-1.5, 0.0, 8)
    layers = Mesh.from_arrays(
        np.concatenate([[[-1, -1, z], [1, -1, z], [1, 1, z], [-1, 1, z]] for z in zs]).astype(float),
        np.concatenate([[[4 * k, 4 * k + 1, 4 * k + 2], [4 * k, 4 * k + 2, 4 * k + 3]] for k in range(8)]))
    sphere = Mesh.from_arrays(*icosphere(2))
    for mesh, extra in ((layers, {}), (sphere, {"cull": "none", "camera": {"eye": [0.0, 0.1, 0.6], "near": 0.05}})):
        for threads in (1, 3):
            frame = render_frame(mesh, _scene(mode, size=(97, 61), **extra), output=output, threads=threads)
            covered = np.isfinite(frame.depth)
            assert 0 < covered.sum() and frame.stats["pixels_covered"] == covered.sum()
            assert np.array_equal(frame.coverage, covered) and frame.coverage is frame.coverage
            assert frame.stats["samples_written"] >= frame.stats["pixels_covered"]
            assert frame.stats["overdraw"] == frame.stats["samples_covered"] / covered.sum()


@pytest.mark.parametrize("threads", [1, 3])
@pytest.mark.parametrize("with_colors", [False, True])
def test_flat_face_points_are_numpys_means_bit_for_bit(threads, with_colors, monkeypatch):
    """Flat mode lights each face at its centroid: the points illuminate_points gathers by face,
    (a + b + c) / 3, must be the bits numpy's mean(axis=1) gives (the reference the accuracy
    figures were measured with), and so must its lit colours be those of the points given whole."""
    from polyshade import workers
    from polyshade.kernels import lighting
    from polyshade.kernels.lighting import EVERY_POINT, illuminate_points, pack_lighting

    monkeypatch.setattr(lighting, "MIN_POINTS_PER_PART", 1)
    rng = np.random.default_rng(7)
    positions = rng.standard_normal((300, 3)) * 10.0 ** rng.uniform(-6, 6, (300, 1))
    triangles = rng.integers(0, 300, (500, 3)).astype(np.int32)
    triangles.flags.writeable = False  # as the mesh's are
    face_normals = rng.standard_normal((500, 3))
    face_normals /= np.linalg.norm(face_normals, axis=1, keepdims=True)
    colors = rng.random((300, 3)) if with_colors else np.array([[0.8, 0.5, 0.3]])
    draw_face = rng.integers(0, 500, 257).astype(np.int32)
    draw_facing = rng.choice([-1, 1], 257).astype(np.int8)
    two_lights = [{"type": "directional", "direction": [-1, 1, 1]},
                  {"type": "point", "position": [0.3, 2.0, 1.0], "color": [0.5, 0.4, 0.9]}]
    scene = _scene("flat", size=(8, 8), lights=two_lights)
    material, lights = pack_lighting(scene, np.array([0.0, 0.0, 3.0]))
    by_face, by_face_8bit = np.full((257, 3), np.nan), np.zeros((257, 3), np.uint8)
    with workers.threads(threads):
        illuminate_points(positions, face_normals, colors, False, material, lights, False, EVERY_POINT, by_face,
                          by_face_8bit, faces=(triangles, draw_face, draw_facing))
    tris = triangles[draw_face]
    centroids = positions[tris].mean(axis=1)
    normals = face_normals[draw_face] * draw_facing[:, None]
    point_colors = colors[tris].mean(axis=1) if with_colors else colors
    given, given_8bit = np.full((257, 3), np.nan), np.zeros((257, 3), np.uint8)
    illuminate_points(centroids, normals, point_colors, False, material, lights, False, EVERY_POINT, given,
                      given_8bit)
    assert np.isfinite(by_face).all() and np.ptp(by_face) > 0
    assert np.array_equal(by_face, given) and np.array_equal(by_face_8bit, given_8bit)
    # A point lit on its own comes out as it did among the others (each column is lit by itself).
    for t in (0, 100, 256):
        one = np.empty((1, 3))
        illuminate_points(centroids[t:t + 1], normals[t:t + 1], point_colors[t:t + 1] if with_colors else colors,
                          False, material, lights, False, EVERY_POINT, one)
        assert np.array_equal(one[0], by_face[t])
