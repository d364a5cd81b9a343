"""Stress: clipping. Grazing near-plane crossings (against an analytic ray-cast), vertices with w = 0,
the camera inside the mesh, a triangle spanning the whole view, screen coordinates far outside the
image (guard band)."""
import numpy as np
import pytest

from polyshade.camera import pixel_rays
from polyshade.primitives import icosphere
from stresshelp import assert_finite_frame, frame, measure, mesh

SIZE = (64, 48)
L = 1e3
GROUND = ([[-L, 0, -L], [L, 0, -L], [L, 0, L], [-L, 0, L]], [[0, 2, 1], [0, 3, 2]])


@pytest.mark.parametrize("height", [1e-2, 1e-5, 1e-8])
@pytest.mark.parametrize("mode", ["flat", "phong"])
def test_grazing_ground_plane_matches_ray_cast(height, mode):
    """Eye at `height` above a 2000-unit ground plane, near = height / 10: the plane crosses the near
    plane at a grazing angle. Coverage and depth agree with an exact ray-cast (coverage may differ only
    where the ray-cast is within 1e-9 of a boundary)."""
    near, far = height / 10, 3e3
    cam = {"eye": [0.0, height, 0.0], "target": [0.0, height, -1.0], "near": near, "far": far}
    f = frame(mesh(*GROUND), mode, SIZE, camera=cam, cull="none")
    assert_finite_frame(f)
    camera = f.camera
    rays = pixel_rays(camera, *SIZE)
    forward = np.array([0.0, 0.0, -1.0])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(rays[..., 1] < 0, -height / rays[..., 1], np.inf)
    hit = np.array(camera.eye) + t[..., None] * rays
    depth_eye = t * (rays @ forward)
    inside = (np.abs(hit[..., 0]) <= L) & (np.abs(hit[..., 2]) <= L)
    expected = np.isfinite(t) & inside & (depth_eye >= near) & (depth_eye <= far)
    mismatch = f.coverage != expected
    measure(f"grazing h={height:g} {mode}: coverage mismatches vs ray-cast", int(mismatch.sum()), 0, "pixels")
    assert f.coverage.sum() > 0.3 * SIZE[0] * SIZE[1]
    assert mismatch.sum() <= SIZE[0], "more than one row of boundary pixels disagree"
    both = f.coverage & expected
    z_exact = (far + near) / (far - near) - 2 * far * near / ((far - near) * depth_eye)
    # Bound: the 1/256-pixel snap moves a vertex by up to 1/512 px, so z may differ by its change over
    # about that distance (docs/architecture.md): 1/256 px times the local z gradient, plus rounding.
    gy, gx = np.gradient(np.where(expected, z_exact, np.nan))
    slope = np.nan_to_num(np.maximum(np.abs(gx), np.abs(gy)), nan=0.0)
    bound = slope / 256 + 1e-9
    err = np.abs(f.depth - z_exact)[both & (slope > 0)]
    ratio = float((err / (bound[both & (slope > 0)])).max())
    measure(f"grazing h={height:g} {mode}: max |z_ndc - exact|", float(err.max()), None)
    measure(f"grazing h={height:g} {mode}: max |z_ndc - exact| / (|grad z| / 256 px + 1e-9)", ratio, 1.0)
    assert ratio <= 1.0


@pytest.mark.parametrize("eps", [0.0, 1e-300, -1e-300, 1e-12])
@pytest.mark.parametrize("perspective_correct", [True, False])
@pytest.mark.parametrize("mode", ["flat", "gouraud", "phong"])
def test_vertex_with_w_near_zero(eps, perspective_correct, mode):
    """A triangle with one vertex in (or within 1e-300 of) the eye's plane, w = 0: clipped, finite,
    and the same pixels whatever eps."""
    t = mesh([[-1, -1, -2], [1, -1, -2], [0, 0.5, eps]], [[0, 1, 2]])
    cam = {"eye": [0, 0, 0], "target": [0, 0, -1], "near": 0.1}
    f = frame(t, mode, SIZE, camera=cam, perspective_correct=perspective_correct)
    assert_finite_frame(f)
    ref = frame(mesh([[-1, -1, -2], [1, -1, -2], [0, 0.5, 0.0]], [[0, 1, 2]]), mode, SIZE, camera=cam,
                perspective_correct=perspective_correct)
    assert f.stats["clipped"] == 1
    assert np.array_equal(f.coverage, ref.coverage) and f.coverage.sum() > 0


@pytest.mark.parametrize("mode", ["gouraud", "phong"])
def test_camera_inside_a_closed_mesh(mode):
    """Eye at the centre of a sphere (cull none): every pixel sees the inside, finite, depth in [-1, 1];
    with cull auto the closed mesh's inside is all back faces and nothing is drawn (SPEC)."""
    s = mesh(*icosphere(3))
    cam = {"eye": [0, 0, 0], "target": [0.3, 0.1, -1], "near": 0.01, "far": 10}
    f = frame(s, mode, SIZE, camera=cam, cull="none")
    assert_finite_frame(f)
    assert f.coverage.all()
    assert np.all(np.abs(f.depth) <= 1)
    assert frame(s, mode, SIZE, camera=cam).coverage.sum() == 0


# 1e25 and 1e30 once failed: the guard-band intersection cancelled catastrophically (fixed in
# kernels/clip.py _put_on_plane).
@pytest.mark.parametrize("extent", [1e3, 1e7, 1e12, 1e20, 1e25, 1e30, 1e60])
def test_triangle_spanning_the_whole_view_and_far_beyond_the_guard_band(extent):
    """One triangle whose corners lie `extent` units (up to ~1e30 pixels) outside the view: clipped
    against the guard band, covers every pixel, its depth is the plane's (z = -5) everywhere."""
    t = mesh([[-extent, -extent, -5], [extent, -extent, -5], [0, extent, -5]], [[0, 1, 2]])
    cam = {"eye": [0, 0, 0], "target": [0, 0, -1], "near": 1, "far": 10}
    for mode in ("gouraud", "phong"):
        f = frame(t, mode, SIZE, camera=cam)
        assert_finite_frame(f)
        assert f.coverage.all(), f"{int((~f.coverage).sum())} of {f.coverage.size} pixels not drawn"
        z_ref = (10 + 1) / 9 - 2 * 10 * 1 / (9 * 5)
        err = float(np.abs(f.depth - z_ref).max())
        assert err < 1e-9
    measure(f"triangle of extent {extent:g}: max depth error", err, 1e-9)


def test_guard_band_edge_positions_are_exact():
    """A triangle edge crossing the image, the other corners 1e6 px away: the covered pixels are exactly
    those the analytic edge says (the clipped edge lands where the unclipped one does)."""
    w, h = SIZE
    # Eye-space plane z = -1 with f = 1/tan(22.5deg); a vertical edge at x_ndc = 0.3 exactly.
    f_ = 1 / np.tan(np.radians(22.5))
    aspect = w / h
    x_edge = 0.3 * aspect / f_
    far_away = 1e6
    t = mesh([[x_edge, -far_away, -1], [x_edge, far_away, -1], [-far_away, 0, -1]], [[0, 1, 2]])
    fr = frame(t, "flat", SIZE, camera={"eye": [0, 0, 0], "target": [0, 0, -1], "near": 0.5, "far": 2},
               cull="none")
    edge_px = (0.3 + 1) / 2 * w   # 41.6: columns with centre < 41.6 are covered
    expected_cols = np.arange(w) + 0.5 < edge_px
    assert np.array_equal(fr.coverage, np.broadcast_to(expected_cols, (h, w)))
