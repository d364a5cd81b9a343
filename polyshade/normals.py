"""Face normals, vertex normals (mean / area / angle / file), crease angle, and the ShadingMesh.

SPEC.md "Normals" is the contract. Everything here is in world space. Terms:

- corner: corner ``k`` of triangle ``f``, numbered ``3 * f + k`` (so ``triangles.reshape(-1)`` lists
  the vertex of every corner);
- welded vertex: ``Mesh.position_ids`` - vertices at exactly the same position are one vertex;
- shading vertex: one per distinct (welded vertex, normal) pair that some corner uses; this is what
  the renderer interpolates over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from polyshade.errors import MeshError, SceneError
from polyshade.kernels import normals as normal_kernels
from polyshade.kernels.normals import assign_shading_vertices, crease_corner_sums, welded_vertex_sums

NORMAL_MODES = ("mean", "area", "angle", "file")

# A sum of face normals shorter than this fraction of the sum of its weights has (nearly) cancelled
# out; its direction is noise, so the corner falls back to its face normal (SPEC: never NaN).
RELATIVE_CANCELLATION = 1e-12
# A file normal shorter than this cannot be normalised meaningfully (file normals are unit-ish).
MIN_FILE_NORMAL_LENGTH = 1e-12
# Last resort for a corner of a zero-area face whose vertex sum also failed: such a face covers no
# pixel, but ShadingMesh.normals must still be unit length.
ARBITRARY_UNIT_NORMAL = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class ShadingMesh:
    """What the renderer consumes; every array is C-contiguous and read-only.

    positions    (k,3) float64  world space, one row per shading vertex
    normals      (k,3) float64  unit length, world space, out of the front side; never NaN
    triangles    (m,3) int32    into positions, same order as Mesh.triangles (reversed as
                                (v0, v2, v1) when the mesh was oriented outward)
    face_normals (m,3) float64  unit normalize(cross(v1-v0, v2-v0)); exactly [0,0,0] when zero-area
    colors       (k,3) float64 | None  linear [0,1] per shading vertex, from Mesh.vertex_colors
    """

    positions: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    face_normals: np.ndarray
    colors: np.ndarray | None


def face_normals_and_cross(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals (m,3) float64 ([0,0,0] for zero-area faces) and the raw cross products (m,3).

    vertices (n,3) float64 world space, triangles (m,3) int into vertices. The cross product is
    cross(v1 - v0, v2 - v0), twice the area-weighted normal.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    triangles = np.ascontiguousarray(triangles)
    unit = np.empty((len(triangles), 3))
    cross = np.empty((len(triangles), 3))
    normal_kernels.face_normals(vertices, triangles, unit, cross)
    return unit, cross


def corner_angles(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The interior angle (radians) at every corner, (m,3) float64; 0 at a zero-length edge.

    atan2(|a x b|, a . b) stays accurate for angles near 0 and pi, where acos of the dot is not.
    """
    p = vertices[triangles]  # (m,3 corners,3 xyz)
    angles = np.empty(triangles.shape, dtype=np.float64)
    for k in range(3):  # three corners, not a loop over faces
        a = p[:, (k + 1) % 3] - p[:, k]
        b = p[:, (k + 2) % 3] - p[:, k]
        cross = np.cross(a, b)
        # Scale-safe |a x b| (see _row_lengths): the plain squares overflow for |v| > 1e77.
        angles[:, k] = np.arctan2(_row_lengths(cross)[0], np.einsum("ij,ij->i", a, b))
    return angles


def _row_lengths(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Euclidean length of every row, without overflow or underflow in the squares.

    Returns (length (n,), scaled (n,3)): scaled = rows / their largest |component| (0 rows stay 0);
    length is NaN for a row with an infinite or NaN component, and may be inf for rows near 1e308.
    Why (tests/test_stress_normals.py, test_stress_scale.py): the plain sqrt(x.x) squares the
    components, so for a mesh scaled by 1e-80 (cross products ~1e-160, squares ~1e-320) or by 1e78
    (squares ~1e312) every face normal came out as [0,0,0] and flat/Gouraud/Phong images were wrong.
    Dividing by the largest component first keeps the squares in [1, 3] (hypot's method).
    """
    scale = np.max(np.abs(vectors), axis=1) if len(vectors) else np.zeros(0)
    usable = np.isfinite(scale) & (scale > 0.0)
    safe = np.where(usable, scale, 1.0)
    scaled = np.where(usable[:, None], vectors / safe[:, None], 0.0)
    with np.errstate(over="ignore"):
        length = np.sqrt(np.einsum("ij,ij->i", scaled, scaled)) * safe
    length = np.where(usable | (scale == 0.0), length, np.nan)  # NaN: a row with inf/NaN components
    return length, scaled


def _normalize_rows(vectors: np.ndarray, min_length) -> tuple[np.ndarray, np.ndarray]:
    """Rows divided by their length, and a mask of the rows longer than min_length (others left 0).

    min_length: a number, or one per row. Scale-safe like _row_lengths (see kernels.normals.unit_row).
    """
    vectors = np.ascontiguousarray(vectors, dtype=np.float64)
    limits = np.ascontiguousarray(np.broadcast_to(np.asarray(min_length, dtype=np.float64), (len(vectors),)))
    unit = np.empty_like(vectors)
    ok = np.empty(len(vectors), dtype=bool)
    normal_kernels.normalize_rows(vectors, limits, unit, ok)
    return unit, ok


def _welded_vertex_sums(corner_welded, face_unit, weight, n_welded):
    """(sums (w,3), weight_sums (w,), corner_count (w,)) of kernels.normals.welded_vertex_sums;
    weight: (m, 1) or (m, 3), _face_weights'."""
    sums, weight_sums = np.empty((n_welded, 3)), np.empty(n_welded)
    corner_count = np.empty(n_welded, np.int64)
    welded_vertex_sums(corner_welded, face_unit, weight, sums, weight_sums, corner_count)
    return sums, weight_sums, corner_count


def _corner_groups(corner_welded: np.ndarray, n_welded: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR grouping of corners by welded vertex: (group_start (w+1,) int64, group_corners (c,) int64)."""
    group_corners = np.argsort(corner_welded, kind="stable").astype(np.int64)
    counts = np.bincount(corner_welded, minlength=n_welded)
    group_start = np.zeros(n_welded + 1, dtype=np.int64)
    np.cumsum(counts, out=group_start[1:])
    return group_start, group_corners


def _face_weights(mode: str, vertices, triangles, cross, face_unit) -> np.ndarray:
    """Weight of each face in the vertex normals of its corners, 0 for zero-area faces: (m, 1) the
    same at every corner (mean: 1, area: the face's area), or (m, 3) one per corner (angle)."""
    nondegenerate = np.any(face_unit != 0.0, axis=1)
    if mode == "mean":
        weight = nondegenerate.astype(np.float64)[:, None]
    elif mode == "area":
        area = 0.5 * _row_lengths(cross)[0]  # scale-safe (see _row_lengths)
        weight = np.where(nondegenerate, area, 0.0)[:, None]
    else:  # angle
        weight = np.where(nondegenerate[:, None], corner_angles(vertices, triangles), 0.0)
    return np.ascontiguousarray(weight)


def _averaged_corner_normals(mode, vertices, triangles, corner_welded, n_welded, face_unit, cross,
                             crease_angle, groups):
    """Unit normal (c,3) per corner from the weighted face normals around its welded vertex.

    Corners whose sum cancels (or that only touch zero-area faces) get their face normal, and
    failing that ARBITRARY_UNIT_NORMAL.
    """
    weight = _face_weights(mode, vertices, triangles, cross, face_unit)
    if crease_angle is None:
        # Every face at the vertex: one sum per welded vertex, shared by its corners.
        sums, weight_sums, _ = _welded_vertex_sums(corner_welded, face_unit, weight, n_welded)
        sums = sums[corner_welded]
        weight_sums = weight_sums[corner_welded]
    else:
        weight = np.broadcast_to(weight, (len(triangles), 3)).reshape(-1)  # (c,): a corner's weight
        contrib = np.repeat(face_unit, 3, axis=0) * weight[:, None]  # (c,3)
        cos_limit = math.cos(math.radians(crease_angle))
        # Tolerance so that faces exactly at the crease angle (e.g. coplanar ones at 0) stay in.
        cos_limit -= 1e-12
        sums, weight_sums = crease_corner_sums(groups[0], groups[1], face_unit,
                                               np.ascontiguousarray(contrib), weight, cos_limit)
    normals, ok = _normalize_rows(sums, RELATIVE_CANCELLATION * weight_sums)
    return _fall_back_to_face_normals(normals, ok, face_unit)


def _fall_back_to_face_normals(normals: np.ndarray, ok: np.ndarray, face_unit: np.ndarray) -> np.ndarray:
    """Replace the corner normals not marked ok by their face normal (or ARBITRARY_UNIT_NORMAL)."""
    bad = np.flatnonzero(~ok)
    if len(bad):
        replacement = face_unit[bad // 3]
        zero = ~np.any(replacement != 0.0, axis=1)
        replacement[zero] = ARBITRARY_UNIT_NORMAL
        normals[bad] = replacement
    return normals


def _file_corner_normals(mesh, triangles, face_unit, reversed_faces: bool) -> np.ndarray:
    """Unit normal (c,3) per corner from the file's per-vertex normals, face normal where unusable.

    When orient_outward reversed the faces, file normals that (mostly) agreed with the file's
    inside-out winding are negated with it (horse.ply: winding and normals both point inward),
    so that they keep pointing out of the front side.
    """
    unit, ok = _normalize_rows(np.asarray(mesh.file_normals, dtype=np.float64), MIN_FILE_NORMAL_LENGTH)
    corner_vertex = triangles.reshape(-1)
    corner_normals = unit[corner_vertex]
    if reversed_faces:
        agreement = np.einsum("ij,ij->", corner_normals, np.repeat(face_unit, 3, axis=0))
        if agreement < 0.0:
            corner_normals = -corner_normals
    return _fall_back_to_face_normals(corner_normals, ok[corner_vertex], face_unit)


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


def validate_shading_options(mesh, normals, crease_angle, orient_outward) -> tuple:
    """The normalised cache key (normals, crease_angle float | None, orient_outward bool), or raise."""
    if normals not in NORMAL_MODES:
        raise SceneError(f"normals: {normals!r} is not one of {', '.join(NORMAL_MODES)}")
    if normals == "file" and mesh.file_normals is None:
        raise MeshError(f"{mesh.path}: normals = 'file', but the file has no vertex normals "
                        f"(OBJ vn / PLY nx ny nz); use mean, area or angle")
    if crease_angle is not None:
        try:
            crease_angle = float(crease_angle)
        except (TypeError, ValueError):
            raise SceneError(f"crease_angle: {crease_angle!r} is not a number of degrees") from None
        if not (0.0 <= crease_angle <= 180.0):
            raise SceneError(f"crease_angle: {crease_angle} is not within 0..180 degrees")
    if normals == "file":
        crease_angle = None  # the file decides where its normals are split
    return normals, crease_angle, bool(orient_outward)


def build_shading_mesh(mesh, normals: str = "mean", crease_angle: float | None = None,
                       orient_outward: bool = False) -> ShadingMesh:
    """Build the renderer's view of ``mesh``: shading vertices with unit normals, see ShadingMesh.

    normals: "mean" | "area" | "angle" | "file" (SPEC "Normals"); crease_angle: degrees or None;
    orient_outward: reverse every face of a closed mesh with negative signed volume.
    """
    normals, crease_angle, orient_outward = validate_shading_options(mesh, normals, crease_angle,
                                                                     orient_outward)
    vertices = mesh.vertices
    triangles = mesh.triangles
    reversed_faces = bool(orient_outward and mesh.closed and mesh.signed_volume < 0.0)
    if reversed_faces:
        triangles = np.ascontiguousarray(triangles[:, [0, 2, 1]])

    face_unit, cross = face_normals_and_cross(vertices, triangles)
    corner_file_vertex = triangles.reshape(-1)
    corner_welded = mesh.position_ids[corner_file_vertex]
    n_welded = int(mesh.position_ids.max()) + 1 if len(mesh.position_ids) else 0

    if normals != "file" and crease_angle is None:
        welded_normals = _shared_vertex_normals(normals, vertices, triangles, corner_welded, n_welded, face_unit,
                                                cross)
        if welded_normals is not None:  # the shading vertices are the welded vertices the faces use
            return _shading_mesh(mesh, vertices, corner_welded, n_welded, welded_normals, corner_file_vertex,
                                 face_unit)

    groups = _corner_groups(corner_welded, n_welded)
    if normals == "file":
        corner_normals = _file_corner_normals(mesh, triangles, face_unit, reversed_faces)
    else:
        corner_normals = _averaged_corner_normals(normals, vertices, triangles, corner_welded, n_welded,
                                                  face_unit, cross, crease_angle, groups)

    corner_vertex, first_corner = assign_shading_vertices(groups[0], groups[1],
                                                          np.ascontiguousarray(corner_normals))
    return _shading_mesh(mesh, vertices, corner_vertex, len(first_corner), corner_normals[first_corner],
                         corner_file_vertex, face_unit)


def _shading_mesh(mesh, vertices, corner_vertex, n_vertices, vertex_normals, corner_file_vertex,
                  face_unit) -> ShadingMesh:
    """The ShadingMesh of shading vertices corner_vertex (c,) int numbers (n_vertices of them, some
    perhaps unused), with vertex_normals (n_vertices, 3) unit normals, renumbered in the order the
    faces first use them (_first_use_order); a vertex's position (and colour) is its first
    corner's file vertex's."""
    order, first_corner, corner_new = _first_use_order(corner_vertex, n_vertices)
    first_file_vertex = corner_file_vertex[first_corner]
    colors = None
    if mesh.vertex_colors is not None:
        colors = _readonly(mesh.vertex_colors[first_file_vertex])
    return ShadingMesh(
        positions=_readonly(_gather_rows(vertices, first_file_vertex)),
        normals=_readonly(_gather_rows(vertex_normals, order)),
        triangles=_readonly(corner_new.reshape(-1, 3)),
        face_normals=_readonly(face_unit),
        colors=colors,
    )


def _gather_rows(source, rows):
    """source[rows] of (n, 3) float64 rows (kernels.normals.gather_rows)."""
    # One signature for every caller: a read-only float64 source, int64 rows.
    source = np.ascontiguousarray(source, dtype=np.float64).view()
    source.setflags(write=False)
    out = np.empty((len(rows), 3))
    normal_kernels.gather_rows(source, np.ascontiguousarray(rows, dtype=np.int64), out)
    return out


def _first_use_order(corner_vertex, n_vertices):
    """(order, first_corner, corner_new): the used vertices renumbered in the order the faces first
    use them (kernels.normals.number_by_first_use).

    The renderer reads its per-vertex arrays (screen positions, channels) face by face; numbered
    this way, consecutive faces read neighbouring rows instead of rows scattered over the whole
    array (an icosphere's midpoint vertices lie far from their faces' corners), which took a third
    of the edge walker's time on 1.3M faces. order: (k,) int64 old number of each new vertex;
    first_corner: (k,) int64 its first corner; corner_new: (c,) int32 the new number of every
    corner's vertex.
    """
    corner_vertex = np.ascontiguousarray(corner_vertex)
    new_id = np.full(n_vertices, -1, np.int32)
    order = np.empty(n_vertices, np.int64)
    first_corner = np.empty(n_vertices, np.int64)
    corner_new = np.empty(len(corner_vertex), np.int32)
    used = normal_kernels.number_by_first_use(corner_vertex, new_id, order, first_corner, corner_new)
    return order[:used], first_corner[:used], corner_new


def _shared_vertex_normals(mode, vertices, triangles, corner_welded, n_welded, face_unit, cross):
    """Fast path without crease angle: one normal per welded vertex, if none needs a fallback.

    Returns the unit normal (n_welded, 3) of every welded vertex (rows of unused ones are 0), or
    None when some vertex sum cancelled (then the per-corner path splits those vertices).
    """
    weight = _face_weights(mode, vertices, triangles, cross, face_unit)
    sums, weight_sums, corner_count = _welded_vertex_sums(corner_welded, face_unit, weight, n_welded)
    normals, ok = _normalize_rows(sums, RELATIVE_CANCELLATION * weight_sums)
    if not np.all(ok[corner_count > 0]):
        return None
    return normals
