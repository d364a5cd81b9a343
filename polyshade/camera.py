"""Look-at, perspective projection and viewport, as SPEC.md and OpenGL define them (float64).

Conventions: world space is right-handed with +y up; eye space looks down -z; clip space is OpenGL's
(x, y, z, w) with the visible volume -w <= x, y, z <= w; NDC is clip / w in [-1, 1]^3; screen space
is pixels with row 0 at the top, x_pix = (x_ndc + 1) / 2 * width, y_pix = (1 - y_ndc) / 2 * height,
and pixel (i, j) sampled at its centre (i + 0.5, j + 0.5).
"""
import math

import numpy as np

# Largest |world coordinate| (mesh vertices, eye, target, light positions, near, far) the renderer
# accepts. Its float64 arithmetic forms products of up to three coordinates (the clip-space facing
# determinant, the mesh's signed volume) and squares them in look_at's norms; beyond ~1e102 these
# overflow (tests/test_stress_scale.py: a 1e103 mesh came out silently wrong, --eye 1e200 crashed).
# 1e100 leaves a margin and lies far beyond float32's 3.4e38.
MAX_COORDINATE = 1e100


def _unit(v, what):
    v = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(v))
    if not n > 0.0 or not math.isfinite(n):
        raise ValueError(f"{what} has no direction: {v.tolist()}")
    return v / n


def _cross(a, b):
    """a x b of two (3,) float64 arrays: np.cross's products and differences, in the same order (the
    same bits), without its axis handling, which took 19 us a call here, 40 us of every frame's set-up."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def look_at(eye, target, up):
    """World-to-eye matrix (4, 4) float64 of a camera at `eye` looking at `target` (gluLookAt).

    The camera looks down its -z axis with `up` projected onto its +y axis.
    """
    eye = np.asarray(eye, dtype=np.float64)
    forward = _unit(np.asarray(target, dtype=np.float64) - eye, "eye - target")
    side = _unit(_cross(forward, np.asarray(up, dtype=np.float64)), "up x view direction")
    true_up = _cross(side, forward)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = side, true_up, -forward
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def perspective(fov_y_deg, aspect, near, far):
    """Eye-to-clip matrix (4, 4) float64 of OpenGL's perspective projection (gluPerspective).

    fov_y_deg is the vertical field of view in degrees, aspect = width / height; points at eye-space
    depth -near map to z_ndc = -1 and at -far to z_ndc = +1.
    """
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    proj = np.zeros((4, 4))
    proj[0, 0] = f / aspect
    proj[1, 1] = f
    proj[2, 2] = (far + near) / (near - far)
    proj[2, 3] = 2.0 * far * near / (near - far)
    proj[3, 2] = -1.0
    return proj


def view_projection(camera, width, height):
    """World-to-clip matrix (4, 4) float64 for a resolved camera (eye, target, up, fov_y, near, far)."""
    view = look_at(camera.eye, camera.target, camera.up)
    proj = perspective(camera.fov_y, width / height, camera.near, camera.far)
    return proj @ view


def ndc_to_screen(x_ndc, y_ndc, width, height):
    """NDC x, y to screen pixels (row 0 at the top), SPEC's viewport transform."""
    return (x_ndc + 1.0) * 0.5 * width, (1.0 - y_ndc) * 0.5 * height


def pixel_rays(camera, width, height):
    """Unit world-space directions (height, width, 3) from the eye through every pixel centre.

    The exact inverse of the projection used by the rasterizer, for ray-cast references.
    """
    i = np.arange(width) + 0.5
    j = np.arange(height) + 0.5
    x_ndc = i / width * 2.0 - 1.0
    y_ndc = 1.0 - j / height * 2.0
    f = 1.0 / math.tan(math.radians(camera.fov_y) / 2.0)
    aspect = width / height
    view = look_at(camera.eye, camera.target, camera.up)
    # In eye space the pixel centre lies on the plane z = -1 at (x_ndc * aspect / f, y_ndc / f).
    xe, ye = np.meshgrid(x_ndc * aspect / f, y_ndc / f)
    dirs_eye = np.stack([xe, ye, -np.ones_like(xe)], axis=-1)
    dirs_world = dirs_eye @ view[:3, :3]  # rows of view[:3,:3] are the camera axes; this applies its transpose
    return dirs_world / np.linalg.norm(dirs_world, axis=-1, keepdims=True)
