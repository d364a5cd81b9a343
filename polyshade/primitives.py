"""Procedural meshes: analytic shapes as triangle meshes, for samples, tests and benchmarks.

Every generator returns ``(vertices, triangles)``:

- ``vertices``: (n, 3) float64, C-contiguous, world space, no two vertices at the same position;
- ``triangles``: (m, 3) int32, C-contiguous, wound counter-clockwise seen from outside, so
  ``cross(v1 - v0, v2 - v0)`` points out of the solid (SPEC.md's face normal convention).

All shapes are closed (every edge shared by exactly two faces, in opposite directions) and centred
at the origin. Output depends only on the arguments (no randomness), so files written from it are
reproducible byte for byte.

Axis conventions (so that reference ray-casts in `polyshade.reference` can match them): the UV
sphere's poles and the bowl's axis are on y (world up); the torus' axis is z (it lies in the
xy-plane, so the default camera on +z looks through its hole).
"""
import math

import numpy as np

# Regular icosahedron on the unit sphere: (+-1, +-phi, 0) and its cyclic permutations.
_PHI = (1.0 + math.sqrt(5.0)) / 2.0
_ICOSAHEDRON_VERTICES = np.array([
    [-1.0, _PHI, 0.0], [1.0, _PHI, 0.0], [-1.0, -_PHI, 0.0], [1.0, -_PHI, 0.0],
    [0.0, -1.0, _PHI], [0.0, 1.0, _PHI], [0.0, -1.0, -_PHI], [0.0, 1.0, -_PHI],
    [_PHI, 0.0, -1.0], [_PHI, 0.0, 1.0], [-_PHI, 0.0, -1.0], [-_PHI, 0.0, 1.0],
]) / math.sqrt(1.0 + _PHI * _PHI)
_ICOSAHEDRON_TRIANGLES = np.array([
    [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
    [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
    [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
    [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
], dtype=np.int64)


def _finish(vertices, triangles):
    """The common output form: C-contiguous float64 vertices and int32 triangles."""
    return (np.ascontiguousarray(vertices, dtype=np.float64),
            np.ascontiguousarray(triangles, dtype=np.int32))


def _subdivide_unit_sphere(vertices, triangles):
    """One loop-free 1-to-4 split of a unit-sphere mesh; midpoints projected onto the sphere.

    vertices (n, 3) float64 on the unit sphere, triangles (m, 3) int64. Returns the finer
    (n + e, 3) vertices (the old ones first, unchanged) and (4m, 3) triangles, e = edge count.
    Each edge's midpoint is created once: edges are keyed by (min, max) vertex id, so the two faces
    sharing an edge find the same new vertex (no duplicate positions, the mesh stays closed).
    """
    n = vertices.shape[0]
    v0, v1, v2 = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    # Edges in face order: (v0,v1) -> midpoint a, (v1,v2) -> b, (v2,v0) -> c, for all faces at once.
    ends_a = np.concatenate([v0, v1, v2])
    ends_b = np.concatenate([v1, v2, v0])
    keys = np.minimum(ends_a, ends_b) * n + np.maximum(ends_a, ends_b)
    unique_keys, edge_of = np.unique(keys, return_inverse=True)  # sorted: deterministic ids
    lo, hi = unique_keys // n, unique_keys % n
    mid = vertices[lo] + vertices[hi]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    m = triangles.shape[0]
    a, b, c = (edge_of[:m] + n, edge_of[m:2 * m] + n, edge_of[2 * m:] + n)
    # The corner triangles and the centre one keep the parent's winding.
    finer = np.stack([
        np.stack([v0, a, c], axis=1),
        np.stack([a, v1, b], axis=1),
        np.stack([c, b, v2], axis=1),
        np.stack([a, b, c], axis=1),
    ], axis=1).reshape(-1, 3)
    return np.concatenate([vertices, mid]), finer


def icosphere(level, radius=1.0):
    """Geodesic sphere: a regular icosahedron split `level` times, 20 * 4**level triangles.

    Vertices: 10 * 4**level + 2, all at distance `radius` from the origin. Level 0 is the
    icosahedron itself. Triangles are near-equilateral everywhere (no poles), which makes this the
    mesh of choice for comparing against an analytic sphere.
    """
    level = int(level)
    if level < 0:
        raise ValueError(f"icosphere level must be >= 0, got {level}")
    vertices, triangles = _ICOSAHEDRON_VERTICES.copy(), _ICOSAHEDRON_TRIANGLES.copy()
    for _ in range(level):
        vertices, triangles = _subdivide_unit_sphere(vertices, triangles)
    return _finish(vertices * float(radius), triangles)


def ellipsoid(level, radii):
    """Axis-aligned ellipsoid: `icosphere(level)` scaled by radii (rx, ry, rz) along x, y, z.

    A positive scale keeps the winding outward. Vertices lie exactly on
    (x/rx)^2 + (y/ry)^2 + (z/rz)^2 = 1; triangles are stretched where the radii differ.
    """
    radii = np.asarray(radii, dtype=np.float64)
    if radii.shape != (3,) or not np.all(radii > 0.0):
        raise ValueError(f"ellipsoid radii must be three positive numbers, got {radii.tolist()}")
    vertices, triangles = icosphere(level)
    return _finish(vertices * radii, triangles)


def _band_triangles(upper, lower):
    """Triangles joining two closed rings of vertex ids, upper (k,) above lower (k,), as a strip.

    Wound outward for a surface whose ring angle phi runs from +x towards +z (x = cos phi,
    z = sin phi) and whose rings are listed top to bottom: quad (a b / c d) -> (a, b, d), (a, d, c).
    """
    a, b = upper, np.roll(upper, -1)
    c, d = lower, np.roll(lower, -1)
    return np.stack([np.stack([a, b, d], axis=1), np.stack([a, d, c], axis=1)], axis=1).reshape(-1, 3)


def _cos_sin(angle):
    """cos and sin of `angle` (array, radians), with |values| < 1e-15 set to exactly 0.

    cos(pi / 2) evaluates to 6e-17 because pi is rounded; snapping keeps e.g. the bowl's rim exactly
    in the plane y = 0 and the sample files free of 1e-17 noise.
    """
    c, s = np.cos(angle), np.sin(angle)
    c[np.abs(c) < 1e-15] = 0.0
    s[np.abs(s) < 1e-15] = 0.0
    return c, s


def _ring(radius, height, n):
    """n points (n, 3) on the circle of `radius` in the plane y = height, phi from +x towards +z."""
    cos_phi, sin_phi = _cos_sin(2.0 * math.pi * np.arange(n) / n)
    return np.stack([radius * cos_phi, np.full(n, float(height)), radius * sin_phi], axis=1)


def _latitude_rings(radius, theta, n):
    """Rings (len(theta) * n, 3) at polar angles `theta` (from +y) on a sphere of `radius`."""
    cos_t, sin_t = _cos_sin(np.asarray(theta, dtype=np.float64))
    return np.concatenate([_ring(radius * st, radius * ct, n) for ct, st in zip(cos_t, sin_t)])


def uv_sphere(n_lat, n_lon, radius=1.0):
    """Latitude-longitude sphere with its poles on the y axis.

    n_lat >= 2 latitude bands (so n_lat - 1 rings of n_lon >= 3 vertices each) plus one vertex per
    pole joined to the nearest ring by a triangle fan: no degenerate (zero-area) pole triangles.
    Vertices: 2 + (n_lat - 1) * n_lon; triangles: 2 * n_lon * (n_lat - 1).
    Triangles shrink towards the poles, which is what it shows next to the icosphere.
    """
    n_lat, n_lon = int(n_lat), int(n_lon)
    if n_lat < 2 or n_lon < 3:
        raise ValueError(f"uv_sphere needs n_lat >= 2 and n_lon >= 3, got {n_lat}, {n_lon}")
    theta = math.pi * np.arange(1, n_lat) / n_lat  # polar angle from +y of each ring
    north, south = 0, 1 + (n_lat - 1) * n_lon
    vertices = np.concatenate([[[0.0, radius, 0.0]], _latitude_rings(radius, theta, n_lon), [[0.0, -radius, 0.0]]])
    ids = 1 + np.arange((n_lat - 1) * n_lon).reshape(n_lat - 1, n_lon)
    top, bottom = ids[0], ids[-1]
    parts = [np.stack([np.full(n_lon, north), np.roll(top, -1), top], axis=1)]
    parts += [_band_triangles(ids[k], ids[k + 1]) for k in range(n_lat - 2)]
    parts.append(np.stack([np.full(n_lon, south), bottom, np.roll(bottom, -1)], axis=1))
    return _finish(vertices, np.concatenate(parts))


def torus(major_radius, minor_radius, n_major, n_minor):
    """Ring torus around the z axis (lying in the xy-plane), centred at the origin.

    Point (i, j) is ((R + r cos v) cos u, (R + r cos v) sin u, r sin v) with u = 2 pi i / n_major,
    v = 2 pi j / n_minor. Needs 0 < minor_radius < major_radius (a ring torus: no self-contact),
    n_major, n_minor >= 3. Vertices n_major * n_minor, triangles 2 * n_major * n_minor.
    Saddle-shaped (negative curvature) on the inside of the ring, and it occludes itself.
    """
    big_r, small_r = float(major_radius), float(minor_radius)
    n_major, n_minor = int(n_major), int(n_minor)
    if not 0.0 < small_r < big_r:
        raise ValueError(f"torus needs 0 < minor_radius < major_radius, got {small_r}, {big_r}")
    if n_major < 3 or n_minor < 3:
        raise ValueError(f"torus needs n_major, n_minor >= 3, got {n_major}, {n_minor}")
    cos_u, sin_u = _cos_sin(2.0 * math.pi * np.arange(n_major) / n_major)
    cos_v, sin_v = _cos_sin(2.0 * math.pi * np.arange(n_minor) / n_minor)
    # (n_major, n_minor): distance of point (i, j) from the axis, and its height.
    ring = np.broadcast_to(big_r + small_r * cos_v[None, :], (n_major, n_minor))
    height = np.broadcast_to(small_r * sin_v[None, :], (n_major, n_minor))
    vertices = np.stack([ring * cos_u[:, None], ring * sin_u[:, None], height], axis=-1).reshape(-1, 3)
    ids = np.arange(n_major * n_minor).reshape(n_major, n_minor)
    a = ids
    b = np.roll(ids, -1, axis=0)   # next u
    c = np.roll(b, -1, axis=1)     # next u, next v
    d = np.roll(ids, -1, axis=1)   # next v
    # d/du x d/dv points outward (at u = v = 0: y x z = +x), hence (a, b, c), (a, c, d).
    triangles = np.stack([np.stack([a, b, c], axis=-1), np.stack([a, c, d], axis=-1)], axis=2).reshape(-1, 3)
    return _finish(vertices, triangles)


def cube(size=2.0):
    """Axis-aligned cube of edge length `size` centred at the origin: 8 shared corners, 12 triangles.

    Corners are shared by three faces each, so averaged ("mean") vertex normals point along the
    diagonals and smooth shading rounds off the edges -- the classic case for a crease angle.
    """
    h = float(size) / 2.0
    if not h > 0.0:
        raise ValueError(f"cube size must be positive, got {size}")
    # Corner k has coordinates (+-h) from its bits: bit 0 -> x, bit 1 -> y, bit 2 -> z.
    vertices = np.array([[(k & 1) * 2 - 1, (k >> 1 & 1) * 2 - 1, (k >> 2 & 1) * 2 - 1] for k in range(8)],
                        dtype=np.float64) * h
    triangles = np.array([
        [0, 2, 3], [0, 3, 1],  # -z
        [4, 5, 7], [4, 7, 6],  # +z
        [0, 4, 6], [0, 6, 2],  # -x
        [1, 3, 7], [1, 7, 5],  # +x
        [0, 1, 5], [0, 5, 4],  # -y
        [2, 6, 7], [2, 7, 3],  # +y
    ])
    return _finish(vertices, triangles)


def bowl(outer_radius=1.0, thickness=0.2, n_lat=12, n_lon=48):
    """Hemispherical bowl with a wall of `thickness`, opening towards +y: the concave sample.

    A closed solid (watertight, so back-face culling applies) made of three surfaces sharing their
    rim vertices: the outer hemisphere (radius R = outer_radius, y <= 0, normals away from the
    centre), the inner hemisphere (radius R - thickness, normals towards the centre, the concave
    part) and the flat annular rim in the plane y = 0 (normal +y). Each hemisphere has n_lat bands
    from the rim to its bottom pole (a triangle fan) and n_lon segments around.
    Vertices 2 * (n_lat * n_lon + 1); triangles 2 * n_lon * (2 * n_lat - 1) + 2 * n_lon.
    Seen from above at an angle, the rim hides part of the inside (self-occlusion), and the rim's
    sharp 90-degree edges show the same averaged-normal rounding as the cube.
    """
    outer, inner = float(outer_radius), float(outer_radius) - float(thickness)
    n_lat, n_lon = int(n_lat), int(n_lon)
    if not 0.0 < inner < outer:
        raise ValueError(f"bowl needs 0 < thickness < outer_radius, got {thickness}, {outer_radius}")
    if n_lat < 1 or n_lon < 3:
        raise ValueError(f"bowl needs n_lat >= 1 and n_lon >= 3, got {n_lat}, {n_lon}")
    # Polar angle from +y: pi/2 at the rim down to just above the bottom pole (pi).
    theta = math.pi / 2.0 + (math.pi / 2.0) * np.arange(n_lat) / n_lat
    per_shell = n_lat * n_lon + 1

    def shell(radius):
        return np.concatenate([_latitude_rings(radius, theta, n_lon), [[0.0, -radius, 0.0]]])

    def shell_triangles(first):
        ids = first + np.arange(n_lat * n_lon).reshape(n_lat, n_lon)
        pole = first + n_lat * n_lon
        parts = [_band_triangles(ids[k], ids[k + 1]) for k in range(n_lat - 1)]
        parts.append(np.stack([np.full(n_lon, pole), ids[-1], np.roll(ids[-1], -1)], axis=1))
        return np.concatenate(parts), ids[0]

    vertices = np.concatenate([shell(outer), shell(inner)])
    outer_tris, outer_rim = shell_triangles(0)
    inner_tris, inner_rim = shell_triangles(per_shell)
    inner_tris = inner_tris[:, ::-1]  # the inner surface faces the centre: reverse its winding
    # Rim annulus, from the outer rim inwards: (O_l, I_l, I_l+1), (O_l, I_l+1, O_l+1) face +y.
    o, o_next = outer_rim, np.roll(outer_rim, -1)
    i, i_next = inner_rim, np.roll(inner_rim, -1)
    rim = np.stack([np.stack([o, i, i_next], axis=1), np.stack([o, i_next, o_next], axis=1)], axis=1).reshape(-1, 3)
    return _finish(vertices, np.concatenate([outer_tris, inner_tris, rim]))
