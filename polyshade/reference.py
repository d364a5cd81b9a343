"""Ground truth: exact per-pixel ray-casts of analytic surfaces, lit by SPEC.md's model.

Each `raycast_*` returns ``(intensity, coverage)``:

- ``intensity``: (height, width, 3) float64, unclamped, unquantised linear RGB; 0 where uncovered;
- ``coverage``: (height, width) bool, True where the ray through the pixel centre hits the surface.

The rays are `polyshade.camera.pixel_rays` (the exact inverse of the rasterizer's projection) from
the camera's eye. A hit counts only if its eye-space depth ``(P - eye) . forward`` lies in
[near, far] (what the rasterizer's near-plane clipping and far-plane test keep); of the hits that
count, the nearest wins. The normal is the surface's exact unit gradient, and the lighting is
`polyshade.kernels.lighting.illuminate_points`, the same function every render mode uses, so a
difference between a render and its reference is geometry and interpolation, never the formula.

``cull`` mirrors SPEC's culling of a closed mesh: True (the default, as `cull = auto` does for a
closed mesh) keeps only hits where the surface faces the eye (ray . N < 0), so that a sphere cut
open by the near plane shows nothing of its inside; False keeps back-facing hits too and lights them
with the normal flipped (SPEC's two-sided lighting, as `cull = none` does).

``camera`` is any object with eye, target, up, fov_y (degrees), near, far; ``material`` and
``lights`` are the packed arrays of `polyshade.kernels.lighting.pack_lighting`, which must have
been packed with this camera's eye (checked).
"""
import numpy as np

from polyshade.camera import pixel_rays
from polyshade.kernels.lighting import EVERY_POINT, M_AMBIENT, M_EYE, M_KD, illuminate_points, material_color


def specular_only_material(material):
    """Copy of a packed material (M_SIZE,) with the ambient and diffuse terms zeroed (ka = kd = 0).

    A ray-cast with it gives each pixel's specular contribution alone, e.g. for
    `polyshade.metrics.highlight_mask`.
    """
    only = np.array(material, dtype=np.float64, copy=True)
    only[M_AMBIENT:M_AMBIENT + 3] = 0.0
    only[M_KD] = 0.0
    return only


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _eye_and_forward(camera):
    eye = np.asarray(camera.eye, dtype=np.float64)
    forward = np.asarray(camera.target, dtype=np.float64) - eye
    return eye, forward / np.linalg.norm(forward)


def _check_material_eye(material, eye):
    # V = normalize(eye - P) comes from the material vector; a different eye there would light the
    # reference for another viewer than the one whose rays it casts.
    packed_eye = np.asarray(material, dtype=np.float64)[M_EYE:M_EYE + 3]
    if not np.allclose(packed_eye, eye, rtol=0.0, atol=1e-12):
        raise ValueError(f"material was packed for eye {packed_eye.tolist()}, camera eye is {eye.tolist()}")


def _quadratic_roots(a, half_b, c):
    """Both real roots (k, 2) of a t^2 + 2 half_b t + c = 0, ascending, NaN where there are none.

    The stable form (q = -(half_b + sign(half_b) sqrt(disc)), roots q / a and c / q) avoids the
    cancellation of -half_b + sqrt(disc) for distant surfaces.
    """
    disc = half_b * half_b - a * c
    real = disc >= 0.0
    sqrt_disc = np.sqrt(np.where(real, disc, 0.0))
    q = -(half_b + np.where(half_b >= 0.0, sqrt_disc, -sqrt_disc))
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = q / a
        t2 = np.where(q != 0.0, c / q, t1)  # q = 0 only for a double root at t = 0
    roots = np.sort(np.stack([t1, t2], axis=-1), axis=-1)
    roots[~real] = np.nan
    return roots


def _hits(camera, width, height, cull, candidates, normal_at):
    """Shared ray-cast geometry: the nearest valid candidate hit per pixel.

    candidates(eye (3,), dirs (k, 3)) -> (k, c) ray parameters t (distance along the unit ray), NaN
    where a ray has fewer than c roots. normal_at(points (k, 3)) -> (k, 3) unit outward normals.
    Returns (points (n, 3), normals (n, 3) unit, towards the eye's side, coverage (H, W) bool),
    points and normals for the covered pixels in row-major order.
    """
    eye, forward = _eye_and_forward(camera)
    dirs = pixel_rays(camera, width, height).reshape(-1, 3)
    t = candidates(eye, dirs)
    depth = t * (dirs @ forward)[:, None]  # eye-space depth of each candidate hit
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(t) & (depth >= camera.near) & (depth <= camera.far)
    if cull:
        # Keep only front-facing hits: the rasterizer culls back faces of a closed mesh, so what
        # lies behind a culled back face (e.g. the far side of a torus) can still be seen.
        points = eye + np.where(valid, t, 0.0)[..., None] * dirs[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):  # rays without a hit sit at the eye
            candidate_normals = normal_at(points.reshape(-1, 3)).reshape(points.shape)
        facing = np.einsum("kcj,kj->kc", candidate_normals, dirs) < 0.0
        valid &= facing
    t_hit = np.where(valid, t, np.inf).min(axis=1)
    hit = np.isfinite(t_hit)
    points = np.ascontiguousarray(eye + t_hit[hit, None] * dirs[hit])
    normals = normal_at(points)
    # Two-sided lighting of a visible back face (only reachable with cull=False).
    back = np.einsum("kj,kj->k", normals, dirs[hit]) > 0.0
    normals = np.ascontiguousarray(np.where(back[:, None], -normals, normals))
    return points, normals, hit.reshape(height, width)


def light_hits(points, normals, coverage, camera, material, lights):
    """(intensity (H, W, 3) float64, coverage): the illumination model at ray-cast hits (see _hits)."""
    _check_material_eye(material, _eye_and_forward(camera)[0])
    lit = np.zeros_like(points)
    material = np.ascontiguousarray(material, dtype=np.float64)
    illuminate_points(points, normals, material_color(material), False, material,
                      np.ascontiguousarray(lights, dtype=np.float64), False, EVERY_POINT, lit)
    intensity = np.zeros(coverage.shape + (3,))
    intensity[coverage] = lit
    return intensity, coverage


def _cast(camera, width, height, material, lights, cull, candidates, normal_at):
    """Shared ray-cast: the nearest valid hit per pixel (_hits), lit."""
    _check_material_eye(material, _eye_and_forward(camera)[0])
    return light_hits(*_hits(camera, width, height, cull, candidates, normal_at), camera, material, lights)


def sphere_hits(center, radius, camera, width, height, cull=True):
    """Where the pixel-centre rays meet the sphere |P - center| = radius, without lighting.

    (points (n, 3), normals (n, 3), coverage (H, W) bool) as _hits returns them: light_hits of these
    is raycast_sphere's image, so a caller that relights one camera often casts only once.
    """
    center = np.asarray(center, dtype=np.float64)
    radius = float(radius)

    def candidates(eye, dirs):
        oc = eye - center
        # |dirs| = 1, so a = 1: t^2 + 2 (oc . d) t + |oc|^2 - r^2 = 0.
        return _quadratic_roots(np.ones(len(dirs)), dirs @ oc, np.full(len(dirs), oc @ oc - radius * radius))

    def normal_at(points):
        return (points - center) / radius

    return _hits(camera, width, height, cull, candidates, normal_at)


def raycast_sphere(center, radius, camera, width, height, material, lights, cull=True):
    """Exact image of the sphere |P - center| = radius: (intensity (H, W, 3) f64, coverage (H, W) bool)."""
    _check_material_eye(material, _eye_and_forward(camera)[0])
    return light_hits(*sphere_hits(center, radius, camera, width, height, cull), camera, material, lights)


def raycast_ellipsoid(center, radii, camera, width, height, material, lights, cull=True):
    """Exact image of the axis-aligned ellipsoid sum(((P - center) / radii)^2) = 1 (see raycast_sphere).

    Intersection in the frame scaled to the unit sphere (the ray parameter t is unchanged by the
    scaling); the normal is the gradient (P - center) / radii^2, normalised.
    """
    center = np.asarray(center, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    if radii.shape != (3,) or not np.all(radii > 0.0):
        raise ValueError(f"ellipsoid radii must be three positive numbers, got {radii.tolist()}")

    def candidates(eye, dirs):
        o = (eye - center) / radii
        d = dirs / radii
        return _quadratic_roots(np.einsum("kj,kj->k", d, d), d @ o, np.full(len(dirs), o @ o - 1.0))

    def normal_at(points):
        return _unit((points - center) / (radii * radii))

    return _cast(camera, width, height, material, lights, cull, candidates, normal_at)


def _torus_frame(axis):
    """(3, 3) rotation whose rows are the torus' local x, y, z (= unit axis) in world space."""
    z = np.asarray(axis, dtype=np.float64)
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def _horner(coeffs, u):
    """Value and derivative of the monic quartic u^4 + c3 u^3 + c2 u^2 + c1 u + c0 (coeffs (k, 4))."""
    value = np.ones_like(u)
    slope = np.zeros_like(u)
    for i in range(4):
        slope = slope * u + value
        value = value * u + coeffs[:, i:i + 1]
    return value, slope


def raycast_torus(center, major_radius, minor_radius, camera, width, height, material, lights,
                  axis=(0.0, 0.0, 1.0), cull=True):
    """Exact image of a ring torus (see raycast_sphere); by default its axis is z, as `primitives.torus`.

    Per ray, in the torus' frame and with the origin moved to the ray's closest approach to the
    centre (which keeps the quartic's coefficients small), the quartic
    (|p|^2 + R^2 - r^2)^2 = 4 R^2 (x^2 + y^2) is solved for all rays at once as the eigenvalues of
    (k, 4, 4) companion matrices. Every eigenvalue's real part is polished by Newton steps and kept
    only if the point lies on the torus by the closed-form distance
    | sqrt((sqrt(x^2 + y^2) - R)^2 + z^2) - r |, so no spurious root survives.
    The normal is exact: from the nearest point of the core circle to P.
    """
    center = np.asarray(center, dtype=np.float64)
    big_r, small_r = float(major_radius), float(minor_radius)
    if not 0.0 < small_r < big_r:
        raise ValueError(f"torus needs 0 < minor_radius < major_radius, got {small_r}, {big_r}")
    frame = _torus_frame(axis)
    bound = big_r + small_r  # bounding sphere radius

    def surface_distance(local):
        rho = np.hypot(local[..., 0], local[..., 1])
        return np.abs(np.hypot(rho - big_r, local[..., 2]) - small_r)

    def candidates(eye, dirs):
        k = len(dirs)
        roots = np.full((k, 4), np.nan)
        d = dirs @ frame.T  # local ray directions, still unit
        o_eye = frame @ (eye - center)
        s0 = -(d @ o_eye)  # t of the closest approach to the centre
        o = o_eye + s0[:, None] * d
        near_torus = np.einsum("kj,kj->k", o, o) <= bound * bound * (1.0 + 1e-9)
        if not near_torus.any():
            return roots
        o, d, s0 = o[near_torus], d[near_torus], s0[near_torus]
        # Ray o + u d (|d| = 1): (u^2 + 2 g u + q)^2 - 4 R^2 (a2 u^2 + a1 u + a0) = 0.
        g = np.einsum("kj,kj->k", o, d)
        q = np.einsum("kj,kj->k", o, o) + big_r * big_r - small_r * small_r
        a2 = d[:, 0] ** 2 + d[:, 1] ** 2
        a1 = 2.0 * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1])
        a0 = o[:, 0] ** 2 + o[:, 1] ** 2
        four_r2 = 4.0 * big_r * big_r
        coeffs = np.stack([4.0 * g, 4.0 * g * g + 2.0 * q - four_r2 * a2,
                           4.0 * g * q - four_r2 * a1, q * q - four_r2 * a0], axis=1)
        companion = np.zeros((len(o), 4, 4))
        companion[:, 0, :] = -coeffs
        companion[:, 1, 0] = companion[:, 2, 1] = companion[:, 3, 2] = 1.0
        u = np.linalg.eigvals(companion).real
        for _ in range(4):
            value, slope = _horner(coeffs, u)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.where(slope != 0.0, value / slope, 0.0)
            u = u - np.where(np.isfinite(step), step, 0.0)
        on_surface = surface_distance(o[:, None, :] + u[..., None] * d[:, None, :]) <= 1e-9 * bound
        roots[near_torus] = np.where(on_surface, s0[:, None] + u, np.nan)
        return roots

    def normal_at(points):
        local = (points - center) @ frame.T
        rho = np.hypot(local[:, 0], local[:, 1])
        core = np.zeros_like(local)  # nearest point of the core circle (radius R in the local xy-plane)
        with np.errstate(divide="ignore", invalid="ignore"):
            core[:, 0] = np.where(rho > 0.0, big_r * local[:, 0] / rho, big_r)
            core[:, 1] = np.where(rho > 0.0, big_r * local[:, 1] / rho, 0.0)
        return _unit(local - core) @ frame

    return _cast(camera, width, height, material, lights, cull, candidates, normal_at)
