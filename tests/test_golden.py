"""Golden images: small renders compared with the PNGs in tests/golden/ (1 unit per channel, exact coverage).

Together the scenes cover every mode (none, flat, gouraud, phong), both reflection models, a point
light, two lights, an open mesh drawn two-sided, near-plane clipping, screen-space interpolation,
and the cube with and without a crease angle. Meshes are made here from polyshade.primitives, so
the goldens do not depend on any file outside the repository.

The goldens are RGBA: alpha is the coverage (255 where covered). On a mismatch the test writes the
actual image and a diff image (|difference| x 16, coverage mismatches in magenta) into its pytest
temporary folder and names both files in the assertion message.

Regenerate them (only after a deliberate change of the rendering, and look at every new image
before committing it) with:

    pytest tests/test_golden.py --regen-golden
"""
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import polyshade
from polyshade import primitives
from polyshade.mesh import Mesh

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
TOLERANCE = 1  # 8-bit units per channel (SPEC.md: float noise at a half may flip the rounding)


def open_hemisphere(n_lat=12, n_lon=32):
    """The lower half (y <= 0) of a UV sphere: an open bowl whose rim lies in the plane y = 0.

    Wound outward like the sphere, so looking into the bowl one sees back faces, which `cull`
    = auto draws (two-sided, normals flipped) because the mesh is open.
    """
    vertices, triangles = primitives.uv_sphere(n_lat, n_lon)
    keep = vertices[triangles][:, :, 1].mean(axis=1) < 0.0
    return vertices, triangles[keep]


def ground_quad():
    """A 4 x 4.2 quad in the plane y = -1 (two triangles, normal +y) whose near edge (z = 2.2) lies
    in front of the eye (z = 3) but closer than the near plane: clipped, with every vertex in front."""
    vertices = np.array([[-2.0, -1.0, 2.2], [2.0, -1.0, 2.2], [2.0, -1.0, -2.0], [-2.0, -1.0, -2.0]])
    triangles = np.array([[0, 1, 2], [0, 2, 3]])
    return vertices, triangles


# name -> (mesh arrays, scene dict as load_scene takes it)
SCENES = {
    # phong mode, Phong reflection, the default directional light, auto-framed camera.
    "sphere_phong": (lambda: primitives.icosphere(3), {
        "width": 96, "height": 96, "mode": "phong", "reflection": "phong"}),
    # gouraud mode, Blinn-Phong, a point light to the upper right, closer than the default camera.
    "sphere_gouraud_blinn_point": (lambda: primitives.icosphere(2), {
        "width": 96, "height": 96, "mode": "gouraud", "reflection": "blinn",
        "material": {"shininess": 16},
        "lights": [{"type": "point", "position": [1.5, 1.5, 2.5]}]}),
    # flat mode; the near plane cuts the front cap off a closed sphere, culling off shows its inside
    # (back faces, lit two-sided); two lights, a white one and a blue one from the lower right.
    "sphere_flat_near_clip": (lambda: primitives.icosphere(1), {
        "width": 96, "height": 96, "mode": "flat", "cull": "none",
        "camera": {"eye": [0.5, 0.5, 2.9], "near": 2.2},
        "lights": [{"type": "directional", "direction": [-1, 1, 1]},
                   {"type": "directional", "direction": [1, -0.5, 1], "color": [0.2, 0.3, 1.0]}]}),
    # none mode: the unlit silhouette of a tilted torus (the hole shows the background).
    "torus_none": (lambda: primitives.torus(1.0, 0.35, 32, 16), {
        "width": 128, "height": 96, "mode": "none", "background": [0.1, 0.1, 0.3],
        "material": {"color": [0.9, 0.9, 0.2]},
        "camera": {"eye": [0, -2.6, 2.6], "fov_y": 50}}),
    # The cube with mean vertex normals and no crease angle: Gouraud rounds its edges off. The light
    # (from above, right and front) lights the three visible faces differently.
    "cube_smooth": (lambda: primitives.cube(2.0), {
        "width": 96, "height": 96, "mode": "gouraud",
        "lights": [{"type": "directional", "direction": [0.4, 1.0, 0.7]}],
        "camera": {"eye": [2.5, 2.0, 3.0]}}),
    # The same cube in phong mode with a 30 degree crease angle: sharp edges, flat faces.
    "cube_crease": (lambda: primitives.cube(2.0), {
        "width": 96, "height": 96, "mode": "phong", "crease_angle": 30,
        "lights": [{"type": "directional", "direction": [0.4, 1.0, 0.7]}],
        "camera": {"eye": [2.5, 2.0, 3.0]}}),
    # An open hemisphere seen from above: its inside is back faces, drawn two-sided under cull auto.
    "bowl_two_sided": (open_hemisphere, {
        "width": 96, "height": 96, "mode": "phong", "material": {"color": [0.3, 0.7, 0.9]},
        "camera": {"eye": [0, 2.2, 2.2], "target": [0, -0.3, 0], "fov_y": 50}}),
    # The ground quad cut by the near plane, lit by a point light just above it, in the lecture's
    # screen-space interpolation: the highlight is smeared along the quad's diagonal (perspective-
    # correct interpolation puts a round highlight below the light).
    "ground_screen_space": (ground_quad, {
        "width": 128, "height": 96, "mode": "phong", "perspective_correct": False,
        "material": {"color": [0.8, 0.8, 0.8], "ks": 0.3, "shininess": 8},
        "lights": [{"type": "point", "position": [0.3, -0.5, 0.3]}],
        "camera": {"eye": [0, 0, 3], "target": [0, -0.8, 0], "near": 1.2, "far": 30}}),
}


def render_golden(name):
    """The RGBA uint8 image of scene `name`."""
    make_mesh, scene = SCENES[name]
    vertices, triangles = make_mesh()
    mesh = Mesh.from_arrays(vertices, triangles, path=f"<{name}>")
    return polyshade.render(mesh, polyshade.load_scene(scene), alpha=True)


def diff_image(actual, expected):
    """|difference| x 16 of the colours; pixels whose coverage differs are magenta."""
    difference = np.abs(actual[..., :3].astype(int) - expected[..., :3].astype(int))
    image = np.clip(difference * 16, 0, 255).astype(np.uint8)
    image[(actual[..., 3] == 255) != (expected[..., 3] == 255)] = (255, 0, 255)
    return image


@pytest.mark.parametrize("name", sorted(SCENES))
def test_golden(name, regen_golden, tmp_path):
    path = GOLDEN_DIR / f"{name}.png"
    actual = render_golden(name)
    assert actual.dtype == np.uint8 and actual.shape[2] == 4
    if regen_golden:
        GOLDEN_DIR.mkdir(exist_ok=True)
        polyshade.write_image(path, actual)
        pytest.skip(f"regenerated {path}")
    assert path.exists(), f"{path} is missing: run `pytest tests/test_golden.py --regen-golden`"
    expected = iio.imread(path)
    assert expected.shape == actual.shape, f"{name}: golden is {expected.shape}, rendered {actual.shape}"

    covered_actual = actual[..., 3] == 255
    covered_expected = expected[..., 3] == 255
    coverage_mismatch = int((covered_actual != covered_expected).sum())
    colour_error = np.abs(actual[..., :3].astype(int) - expected[..., :3].astype(int))
    worst = int(colour_error.max())
    if coverage_mismatch or worst > TOLERANCE:
        actual_path = tmp_path / f"{name}.actual.png"
        diff_path = tmp_path / f"{name}.diff.png"
        polyshade.write_image(actual_path, actual)
        polyshade.write_image(diff_path, diff_image(actual, expected))
        pytest.fail(f"{name}: {coverage_mismatch} pixels differ in coverage, colour error up to {worst} "
                    f"(> {TOLERANCE}) at {int((colour_error > TOLERANCE).any(axis=2).sum())} pixels\n"
                    f"  golden: {path}\n  actual: {actual_path}\n  diff:   {diff_path}\n"
                    f"  (if the change is intended: pytest tests/test_golden.py --regen-golden)")


def test_the_goldens_are_all_used():
    """Every PNG in tests/golden/ belongs to a scene here (a renamed scene leaves no stale golden)."""
    on_disk = {p.stem for p in GOLDEN_DIR.glob("*.png")}
    assert on_disk <= set(SCENES), f"stale goldens: {sorted(on_disk - set(SCENES))}"
