"""polyshade.reference: hand-computed pixels, analytic silhouettes, near/far, sphere = ellipsoid."""
import math
from collections import namedtuple
from types import SimpleNamespace

import numpy as np
import pytest

from polyshade.camera import pixel_rays
from polyshade.kernels.lighting import EVERY_POINT, illuminate_points, material_color, pack_lighting
from polyshade.reference import (raycast_ellipsoid, raycast_sphere, raycast_torus,
                                 specular_only_material)

Camera = namedtuple("Camera", "eye target up fov_y near far")

# SPEC's defaults.
CAMERA = Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_y=45.0, near=0.1, far=100.0)
COLOR = np.array([0.9, 0.5, 0.2])
KA, KD, KS, SHININESS = 0.2, 0.7, 0.5, 32.0


def default_scene(reflection="phong"):
    return SimpleNamespace(
        material=SimpleNamespace(color=tuple(COLOR), ka=KA, kd=KD, ks=KS, shininess=SHININESS),
        ambient=(1.0, 1.0, 1.0), reflection=reflection,
        lights=[SimpleNamespace(type="directional", direction=(-1.0, 1.0, 1.0), position=None,
                                color=(1.0, 1.0, 1.0), attenuation=None)])


def packed(camera=CAMERA, reflection="phong"):
    return pack_lighting(default_scene(reflection), np.asarray(camera.eye, dtype=np.float64))


def expected_centre_intensity():
    """By hand: P = (0, 0, 1), N = V = +z, L = (-1, 1, 1) / sqrt(3)."""
    n_dot_l = 1.0 / math.sqrt(3.0)
    # R = 2 (N.L) N - L = (1, -1, 1) / sqrt(3), so R.V = 1 / sqrt(3).
    r_dot_v = 1.0 / math.sqrt(3.0)
    return KA * COLOR + KD * n_dot_l * COLOR + KS * r_dot_v ** SHININESS


def silhouette_radius_px(radius, distance, fov_y, height):
    """Pixel radius of a sphere's on-axis silhouette: tan(asin(r / d)) on the z = -1 image plane."""
    tan_half_angle = radius / math.sqrt(distance * distance - radius * radius)
    return tan_half_angle / math.tan(math.radians(fov_y) / 2.0) * height / 2.0


def centre_distance_px(width, height):
    j, i = np.mgrid[0:height, 0:width]
    return np.hypot(i + 0.5 - width / 2.0, j + 0.5 - height / 2.0)


def test_centre_pixel_by_hand():
    # Odd size: the ray through the centre of pixel (32, 32) is exactly the view axis.
    material, lights = packed()
    intensity, coverage = raycast_sphere((0, 0, 0), 1.0, CAMERA, 65, 65, material, lights)
    assert intensity.shape == (65, 65, 3) and intensity.dtype == np.float64 and coverage.dtype == bool
    assert coverage[32, 32]
    np.testing.assert_allclose(intensity[32, 32], expected_centre_intensity(), rtol=1e-12)
    assert (intensity[~coverage] == 0.0).all()


def test_blinn_centre_pixel_by_hand():
    material, lights = packed(reflection="blinn")
    intensity, _ = raycast_sphere((0, 0, 0), 1.0, CAMERA, 65, 65, material, lights)
    # H = normalize(L + V) with V = +z: (-1, 1, 1 + sqrt(3)) / |.|, N.H = its z component.
    h = np.array([-1.0, 1.0, 1.0 + math.sqrt(3.0)])
    n_dot_h = h[2] / np.linalg.norm(h)
    expected = KA * COLOR + KD / math.sqrt(3.0) * COLOR + KS * n_dot_h ** SHININESS
    np.testing.assert_allclose(intensity[32, 32], expected, rtol=1e-12)


def test_intensity_is_unclamped_and_highlight_is_where_expected():
    material, lights = packed()
    intensity, coverage = raycast_sphere((0, 0, 0), 1.0, CAMERA, 121, 121, material, lights)
    peak = np.unravel_index(np.argmax(intensity[..., 2]), coverage.shape)
    # The highlight sits where N bisects L and V: upper left of the centre.
    assert peak[0] < 60 and peak[1] < 60
    assert intensity.max() > 1.0  # 0.2 * 0.9 + 0.7 * 0.9 + 0.5 > 1: not clamped


@pytest.mark.parametrize("width, height", [(200, 150), (151, 161)])
def test_sphere_silhouette(width, height):
    material, lights = packed()
    _, coverage = raycast_sphere((0, 0, 0), 1.0, CAMERA, width, height, material, lights)
    r_px = silhouette_radius_px(1.0, 3.0, CAMERA.fov_y, height)
    d = centre_distance_px(width, height)
    # Per pixel: covered exactly when the pixel centre lies inside the projected disk.
    clear = np.abs(d - r_px) > 1e-6
    assert np.array_equal(coverage[clear], (d < r_px)[clear])
    # And in total, within the perimeter's worth of pixels of the disk's area.
    assert abs(coverage.sum() - math.pi * r_px ** 2) < 2.0 * math.pi * r_px * 0.5


def test_off_centre_sphere_silhouette_is_an_ellipse_not_a_miss():
    # Sanity of the world/eye transforms: a sphere moved right appears right of centre.
    material, lights = packed()
    _, coverage = raycast_sphere((0.8, 0.0, 0.0), 0.5, CAMERA, 120, 90, material, lights)
    columns = np.nonzero(coverage.any(axis=0))[0]
    assert columns.min() > 60 and coverage.sum() > 0


def test_near_and_far_planes():
    width = height = 81
    material, lights = packed()
    _, full = raycast_sphere((0, 0, 0), 1.0, CAMERA, width, height, material, lights)
    # The front surface spans eye-space depths 2 (centre) to 8/3 (silhouette).
    _, near_cut = raycast_sphere((0, 0, 0), 1.0, CAMERA._replace(near=2.5), width, height, material, lights)
    _, far_cut = raycast_sphere((0, 0, 0), 1.0, CAMERA._replace(far=2.5), width, height, material, lights)
    assert near_cut.sum() > 0 and far_cut.sum() > 0
    assert not (near_cut & far_cut).any()
    assert np.array_equal(near_cut | far_cut, full)
    assert far_cut[40, 40] and not near_cut[40, 40]
    # Depth, not distance along the ray: the plane depth 2.5 cuts at the same radius in every
    # direction (a circle); the hit on pixel row 40 at column c has depth 3 - z(c).
    rays = pixel_rays(CAMERA, width, height)[40]
    b = rays @ np.array([0.0, 0.0, 3.0])
    with np.errstate(invalid="ignore"):  # NaN for rays that miss
        t_front = -b - np.sqrt(b * b - 8.0)  # |eye| = 3, r = 1
    depth = t_front * -rays[:, 2]
    ok = np.isfinite(depth) & (np.abs(depth - 2.5) > 1e-9)
    assert np.array_equal(far_cut[40][ok], (depth <= 2.5)[ok])
    # Everything beyond the far plane: nothing at all.
    _, none = raycast_sphere((0, 0, 0), 1.0, CAMERA._replace(far=1.9), width, height, material, lights)
    assert not none.any()


def test_near_plane_inside_two_sided():
    # With the front cut away, cull=False shows the inside of the back half, lit with the flipped
    # normal: at the centre P = (0, 0, -1), N = -(0, 0, -1) = +z, V = +z: the same as the front.
    material, lights = packed()
    camera = CAMERA._replace(near=3.0)
    intensity, coverage = raycast_sphere((0, 0, 0), 1.0, camera, 65, 65, material, lights, cull=False)
    assert coverage[32, 32]
    np.testing.assert_allclose(intensity[32, 32], expected_centre_intensity(), rtol=1e-12)
    _, culled = raycast_sphere((0, 0, 0), 1.0, camera, 65, 65, material, lights)
    assert not culled.any()  # only back faces remain, and they are culled


def test_material_packed_for_another_eye_is_refused():
    material, lights = packed(CAMERA._replace(eye=(0.0, 0.0, 4.0)))
    with pytest.raises(ValueError):
        raycast_sphere((0, 0, 0), 1.0, CAMERA, 8, 8, material, lights)


@pytest.mark.parametrize("camera", [CAMERA, Camera((2.0, 1.5, 2.5), (0.1, -0.2, 0.0), (0, 1, 0), 60.0, 0.1, 100.0)])
def test_ellipsoid_with_equal_radii_is_the_sphere(camera):
    material, lights = packed(camera)
    sphere = raycast_sphere((0.1, -0.2, 0.0), 0.9, camera, 96, 72, material, lights)
    ellipsoid = raycast_ellipsoid((0.1, -0.2, 0.0), (0.9, 0.9, 0.9), camera, 96, 72, material, lights)
    assert sphere[1].sum() > 500
    assert np.array_equal(sphere[1], ellipsoid[1])
    np.testing.assert_allclose(ellipsoid[0], sphere[0], rtol=0.0, atol=1e-12)


def test_ellipsoid_silhouette_and_normal():
    # Radii (a, a, c) seen along its axis: a circular silhouette through the tangent point of the
    # ellipse x^2/a^2 + z^2/c^2 = 1 from (0, D): z_t = c^2 / D, x_t = a sqrt(1 - c^2 / D^2).
    a, c, distance = 1.0, 0.5, 3.0
    width = height = 101
    material, lights = packed()
    intensity, coverage = raycast_ellipsoid((0, 0, 0), (a, a, c), CAMERA, width, height, material, lights)
    z_t, x_t = c * c / distance, a * math.sqrt(1.0 - c * c / distance ** 2)
    r_px = x_t / (distance - z_t) / math.tan(math.radians(CAMERA.fov_y) / 2.0) * height / 2.0
    d = centre_distance_px(width, height)
    clear = np.abs(d - r_px) > 1e-6
    assert np.array_equal(coverage[clear], (d < r_px)[clear])
    # At the centre, P = (0, 0, c) and N = +z: the same light as the sphere's centre.
    np.testing.assert_allclose(intensity[50, 50], expected_centre_intensity(), rtol=1e-12)
    # Off the axis the normal is the gradient, not the radial direction: compare one pixel to a
    # hand-built hit on a stretched ellipsoid.
    radii = np.array([1.3, 0.7, 0.9])
    intensity, coverage = raycast_ellipsoid((0, 0, 0), radii, CAMERA, width, height, material, lights)
    ray = pixel_rays(CAMERA, width, height)[35, 62]
    eye = np.array(CAMERA.eye)
    qa, qb, qc = np.sum((ray / radii) ** 2), np.sum(eye * ray / radii ** 2), np.sum((eye / radii) ** 2) - 1.0
    t = (-qb - math.sqrt(qb * qb - qa * qc)) / qa
    point = eye + t * ray
    normal = point / radii ** 2
    normal /= np.linalg.norm(normal)
    out = np.zeros((1, 3))
    illuminate_points(point[None], normal[None], material_color(material), False, material, lights, False, EVERY_POINT, out)
    assert coverage[35, 62]
    np.testing.assert_allclose(intensity[35, 62], out[0], rtol=1e-10)


def torus_distance(points, center, big_r, small_r, axis):
    """Closed-form distance to a torus, in the test's own terms (no frame: project on the axis)."""
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    p = points - center
    z = p @ axis
    rho = np.linalg.norm(p - z[..., None] * axis, axis=-1)
    return np.hypot(rho - big_r, z) - small_r


@pytest.mark.parametrize("axis", [(0.0, 0.0, 1.0), (0.3, 1.0, 0.5)])
def test_torus_matches_sphere_tracing(axis):
    center, big_r, small_r = np.array([0.1, 0.0, -0.2]), 1.0, 0.35
    camera = Camera((0.5, -2.5, 2.0), (0.0, 0.0, 0.0), (0, 1, 0), 50.0, 0.1, 100.0)
    width, height = 64, 48
    material, lights = packed(camera)
    intensity, coverage = raycast_torus(center, big_r, small_r, camera, width, height, material, lights, axis=axis)
    # Independent: march each ray by the signed distance (never overshoots a surface).
    eye = np.array(camera.eye)
    rays = pixel_rays(camera, width, height).reshape(-1, 3)
    t = np.zeros(len(rays))
    for _ in range(400):
        t += torus_distance(eye + t[:, None] * rays, center, big_r, small_r, axis)
    points = eye + t[:, None] * rays
    marched = np.abs(torus_distance(points, center, big_r, small_r, axis)) < 1e-9
    coverage = coverage.reshape(-1)
    # Every marched hit is found; marching converges slowly along rays that graze the surface, so a
    # few hits only the ray-cast finds are allowed (checked by hand: those rays do dip inside).
    assert marched.sum() > 500 and not (marched & ~coverage).any()
    assert (coverage & ~marched).sum() <= 0.01 * coverage.sum()
    both = coverage & marched
    h = 1e-6  # normal = numerical gradient of the distance
    grad = np.stack([(torus_distance(points[both] + h * e, center, big_r, small_r, axis)
                      - torus_distance(points[both] - h * e, center, big_r, small_r, axis)) / (2 * h)
                     for e in np.eye(3)], axis=1)
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    expected = np.zeros((both.sum(), 3))
    illuminate_points(np.ascontiguousarray(points[both]), np.ascontiguousarray(grad), material_color(material), False,
                      material, lights, False, EVERY_POINT, expected)
    np.testing.assert_allclose(intensity.reshape(-1, 3)[both], expected, rtol=0.0, atol=1e-5)


def test_torus_face_on_has_a_hole():
    material, lights = packed()
    _, coverage = raycast_torus((0, 0, 0), 1.0, 0.35, CAMERA, 65, 65, material, lights)
    assert not coverage[32, 32] and coverage.sum() > 500
    # Row 32 goes through the axis: covered from the tangent of the outer to the inner rim.
    row = np.nonzero(coverage[32])[0]
    assert row.min() < 16 and row.max() > 48 and not coverage[32, 28:37].any()


def test_specular_only_material():
    material, lights = packed()
    spec, coverage = raycast_sphere((0, 0, 0), 1.0, CAMERA, 65, 65, specular_only_material(material), lights)
    np.testing.assert_allclose(spec[32, 32], KS * (1.0 / math.sqrt(3.0)) ** SHININESS, rtol=1e-12)
    full, _ = raycast_sphere((0, 0, 0), 1.0, CAMERA, 65, 65, material, lights)
    assert (spec[coverage] <= full[coverage]).all() and spec.max() > 0.4
