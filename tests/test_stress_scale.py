"""Stress: scale and position. The same mesh scaled by 1e-6 .. 1e6 and translated by up to 1e6 times its
size, auto-framed, gives the same image within 1 unit; coordinates near the float32 limit (and far
beyond) give a correct image or a clear error, never an overflow."""
import itertools
import subprocess
import sys

import numpy as np
import pytest

from polyshade.errors import MeshError, SceneError
from polyshade.primitives import icosphere, torus
from stresshelp import assert_finite_frame, frame, image, max_diff, measure, mesh

SIZE = (64, 48)
SCALES = [1e-6, 1e-3, 1.0, 1e3, 1e6]
SHIFTS = [0.0, 1e3, 1e6]          # translation, in multiples of the mesh's size
# Default run: the corners of the grid; --runslow: all of it.
SAMPLED = {(1e-6, 1e6), (1e6, 1e6), (1e-6, 0.0), (1e6, 0.0), (1.0, 1e6)}
GRID = [pytest.param(s, t, marks=() if (s, t) in SAMPLED else pytest.mark.slow)
        for s, t in itertools.product(SCALES, SHIFTS)]


@pytest.fixture(scope="module")
def base():
    v, t = torus(1.0, 0.4, 24, 12) if _has_torus_signature() else icosphere(2)
    return v, t


def _has_torus_signature():
    try:
        torus(1.0, 0.4, 24, 12)
        return True
    except TypeError:
        return False


_reference = {}


def _ref(base, mode):
    if mode not in _reference:
        _reference[mode] = image(mesh(*base), mode, SIZE)
    return _reference[mode]


@pytest.mark.parametrize("mode", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("scale,shift", GRID)
def test_scaled_and_translated_mesh_gives_the_same_image(base, mode, scale, shift):
    """Scale s and translation shift * size, auto-framed: max difference <= 1 unit, same coverage."""
    v, t = base
    size = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    moved = v * scale + np.array([1.0, -0.6, 0.8]) * shift * size * scale
    f = frame(mesh(moved, t), mode, SIZE)
    assert_finite_frame(f)
    got = image(mesh(moved, t), mode, SIZE)
    ref = _ref(base, mode)
    diff = max_diff(got, ref)
    measure(f"scale {scale:g}, shift {shift:g} x size, {mode}: max diff", diff, 1, "8-bit units")
    assert diff <= 1


@pytest.mark.parametrize("scale", [1e-100, 1e-80, pytest.param(1e-40, marks=pytest.mark.slow),
                                   3.4e38, pytest.param(1e60, marks=pytest.mark.slow), 1e78, 1e99])
def test_extreme_scales_still_render_correctly(base, scale):
    """Scales far outside 1e-6..1e6 (down to 1e-100, up to the 1e100 limit, float32's 3.4e38 included):
    the same image within 1 unit. (Before the fix in normals.py every face normal underflowed or
    overflowed to [0,0,0] beyond 1e-80 / 1e78.)"""
    v, t = base
    worst = 0
    for mode in ("flat", "gouraud", "phong"):
        f = frame(mesh(v * scale, t), mode, SIZE)
        assert_finite_frame(f)
        worst = max(worst, max_diff(image(mesh(v * scale, t), mode, SIZE), _ref(base, mode)))
    measure(f"scale {scale:g}: max diff over flat/gouraud/phong", worst, 1, "8-bit units")
    assert worst <= 1


def _triangle_at(big):
    v = [[-big, -big, 0.0], [big, -big, 0.0], [0.0, big, 0.0]]
    cam = {"eye": [0.3 * big, 0.2 * big, 4 * big], "target": [0.0, 0.0, 0.0], "near": big, "far": 8 * big}
    return mesh(v, [[0, 1, 2]]), cam


@pytest.mark.parametrize("big", [3.4e38, 1e38, 1e-38])
def test_float32_limit_coordinates_do_not_overflow(big):
    """A triangle with coordinates at +-3.4e38 (float32's max; and at 1e-38, its smallest normal),
    explicit camera scaled with it: finite, and the same image as at scale 1 within 1 unit."""
    worst = 0
    for mode in ("flat", "gouraud", "phong"):
        m, cam = _triangle_at(big)
        f = frame(m, mode, SIZE, camera=cam)
        assert_finite_frame(f)
        ref_mesh, ref_cam = _triangle_at(1.0)
        worst = max(worst, max_diff(image(m, mode, SIZE, camera=cam), image(ref_mesh, mode, SIZE, camera=ref_cam)))
        assert f.coverage.sum() > 300
    measure(f"triangle at +-{big:g}, explicit camera: max diff vs scale 1", worst, 1, "8-bit units")
    assert worst <= 1


@pytest.mark.parametrize("value", [1.01e100, 1e200, 1.7e308])
def test_coordinates_beyond_the_limit_are_a_clear_mesh_error(value):
    """|coordinate| > 1e100: MeshError naming the vertex (was: a wrong image at 1e103, a ValueError
    from polyshade.camera at 1e200)."""
    with pytest.raises(MeshError, match="vertex 2 has a coordinate beyond"):
        mesh([[0, 0, 0], [value, 0, 0], [0, 1, 0]], [[0, 1, 2]])


def test_too_small_to_auto_frame_is_a_clear_scene_error(base):
    """A mesh of radius < 1e-100 cannot be auto-framed: SceneError (was: framed as r = 1, empty image)."""
    v, t = base
    with pytest.raises(SceneError, match="cannot auto-frame a mesh this small"):
        frame(mesh(v * 1e-110, t), "flat", SIZE)


@pytest.mark.parametrize("key,value", [("eye", "1e200,0,0"), ("target", "0,0,-1e150")])
def test_huge_camera_coordinates_are_a_one_line_error(tmp_path, key, value):
    """`polyshade render --eye 1e200,0,0`: one-line error, exit 2 (was: ValueError traceback)."""
    out = tmp_path / "out.png"
    run = subprocess.run([sys.executable, "-m", "polyshade", "render", f"--{key}", value, "-o", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr and len(run.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_point_light_position_limit():
    """A point light at 1e200 is rejected with a SceneError naming the key."""
    with pytest.raises(SceneError, match=r"lights\[0\]\.position"):
        frame(mesh(*icosphere(1)), "phong", SIZE, lights=[{"type": "point", "position": [1e200, 0, 0]}])
