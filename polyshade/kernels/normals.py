"""Compiled loops of the normal computation: what numpy cannot express without O(valence^2) memory
(the crease-angle kernels), and one-pass versions of what numpy did with several (m,3)
temporaries (face normals, vertex sums, normalisation: most of the preparation time of a
1.3M-face mesh).

The crease kernels walk the corners of a mesh grouped by welded vertex (CSR layout: the corners of
welded vertex ``w`` are ``group_corners[group_start[w]:group_start[w + 1]]``, in increasing corner
order). A corner is ``3 * face + k`` for corner ``k`` of triangle ``face``. Plain contiguous arrays
in and out.
"""
import math

import numpy as np
from .jit import njit


@njit(cache=True)
def crease_corner_sums(group_start, group_corners, face_normals, corner_contrib, corner_weight, cos_limit):
    """Per corner, the sum of the contributions of the faces at its welded vertex within the crease.

    group_start    (w+1,) int64   CSR offsets into group_corners
    group_corners  (c,)   int64   corners sorted by welded vertex id (stable: file order in a group)
    face_normals   (m,3)  float64 unit face normals, [0,0,0] for degenerate faces
    corner_contrib (c,3)  float64 weighted normal each corner's face adds at that corner
    corner_weight  (c,)   float64 the weight alone (for the "too short to normalise" test)
    cos_limit      float  cos(crease angle); a face g joins face f's corner when n_f . n_g >= cos_limit

    Returns (sums (c,3) float64, weight_sums (c,) float64), indexed by corner. The corner's own face
    is always included (its own dot product can round below cos(0) = 1). Summation runs in group
    order for every corner, so corners with the same set of faces get bitwise equal sums.
    """
    n_corners = group_corners.shape[0]
    sums = np.zeros((n_corners, 3))
    weight_sums = np.zeros(n_corners)
    n_groups = group_start.shape[0] - 1
    for w in range(n_groups):
        begin = group_start[w]
        end = group_start[w + 1]
        for a in range(begin, end):
            ca = group_corners[a]
            fa = ca // 3
            nax = face_normals[fa, 0]
            nay = face_normals[fa, 1]
            naz = face_normals[fa, 2]
            sx = 0.0
            sy = 0.0
            sz = 0.0
            sw = 0.0
            for b in range(begin, end):
                cb = group_corners[b]
                fb = cb // 3
                if cb != ca:
                    d = nax * face_normals[fb, 0] + nay * face_normals[fb, 1] + naz * face_normals[fb, 2]
                    if d < cos_limit:
                        continue
                sx += corner_contrib[cb, 0]
                sy += corner_contrib[cb, 1]
                sz += corner_contrib[cb, 2]
                sw += corner_weight[cb]
            sums[ca, 0] = sx
            sums[ca, 1] = sy
            sums[ca, 2] = sz
            weight_sums[ca] = sw
    return sums, weight_sums


@njit(cache=True)
def assign_shading_vertices(group_start, group_corners, corner_normals):
    """Give every corner a shading vertex: one per distinct (welded vertex, normal) pair.

    group_start    (w+1,) int64   CSR offsets into group_corners
    group_corners  (c,)   int64   corners sorted by welded vertex id (stable)
    corner_normals (c,3)  float64 the unit normal of each corner (indexed by corner)

    Returns (corner_vertex (c,) int32 shading vertex of each corner, first_corner (k,) int64 the
    first corner (in group order, i.e. file order) that uses each shading vertex). Normals are
    compared exactly; a group's distinct normals are few, so the scan is O(corners * distinct).
    """
    n_corners = group_corners.shape[0]
    corner_vertex = np.empty(n_corners, dtype=np.int32)
    first_corner = np.empty(n_corners, dtype=np.int64)
    count = 0
    n_groups = group_start.shape[0] - 1
    for w in range(n_groups):
        begin = group_start[w]
        end = group_start[w + 1]
        group_first = count
        for a in range(begin, end):
            ca = group_corners[a]
            x = corner_normals[ca, 0]
            y = corner_normals[ca, 1]
            z = corner_normals[ca, 2]
            found = -1
            for s in range(group_first, count):
                cs = first_corner[s]
                if corner_normals[cs, 0] == x and corner_normals[cs, 1] == y and corner_normals[cs, 2] == z:
                    found = s
                    break
            if found < 0:
                first_corner[count] = ca
                found = count
                count += 1
            corner_vertex[ca] = found
    return corner_vertex, first_corner[:count].copy()


@njit(cache=True, nogil=True)
def welded_vertex_sums(corner_welded, face_normals, weight, sums, weight_sums, corner_count):
    """Per welded vertex, the weighted sum of the normals of the faces around it, in one pass.

    corner_welded (c,) welded vertex id of each corner; face_normals (m,3) unit; weight (m, 3) the
    weight of face f at its corner k (weight[f, k]), or (m, 1) one weight a face for all three
    corners (mean, area: no (c,) array of repeated weights). Outputs, zeroed here: sums (w,3)
    float64, weight_sums (w,) float64, corner_count (w,) int64. Corners are added in corner order,
    so the sums are bit for bit those of np.bincount(corner_welded, weights=...) over the repeated
    face normals, without the (c,3) temporaries (a third of the preparation time of a 1.3M-face
    mesh).
    """
    sums[:] = 0.0
    weight_sums[:] = 0.0
    corner_count[:] = 0
    per_corner = weight.shape[1] == 3
    for c in range(corner_welded.shape[0]):
        v = corner_welded[c]
        f = c // 3
        w = weight[f, c - 3 * f] if per_corner else weight[f, 0]
        sums[v, 0] += face_normals[f, 0] * w
        sums[v, 1] += face_normals[f, 1] * w
        sums[v, 2] += face_normals[f, 2] * w
        weight_sums[v] += w
        corner_count[v] += 1


@njit(cache=True)
def unit_row(x, y, z, min_length):
    """(ux, uy, uz, ok): (x, y, z) divided by its length, and whether the length is above
    min_length (and above 0, and finite); (0, 0, 0, False) otherwise.

    Scale-safe as polyshade.normals._row_lengths explains: the components are divided by the
    largest |component| before squaring, so lengths near 1e-160 or 1e160 do not underflow or
    overflow.
    """
    ax = abs(x)
    ay = abs(y)
    az = abs(z)
    if ax != ax or ay != ay or az != az:
        return 0.0, 0.0, 0.0, False  # a NaN component: length NaN
    scale = max(ax, max(ay, az))
    if scale == 0.0 or scale == np.inf:
        return 0.0, 0.0, 0.0, False  # zero length, or an infinite component (length NaN)
    sx = x / scale
    sy = y / scale
    sz = z / scale
    # (x^2 + z^2) + y^2: the order in which numpy's einsum("ij,ij->i") adds three products, which
    # the numpy formulation this replaced used; so the normals, and the images, kept their bits.
    scaled_length = math.sqrt((sx * sx + sz * sz) + sy * sy)
    length = scaled_length * scale
    if not (length > min_length and length > 0.0):
        return 0.0, 0.0, 0.0, False
    return sx / scaled_length, sy / scaled_length, sz / scaled_length, True


@njit(cache=True, nogil=True)
def face_normals(vertices, triangles, unit, cross):
    """Per face: cross = (v1 - v0) x (v2 - v0) and its unit vector ([0, 0, 0] for zero area).

    vertices (n,3) float64, triangles (m,3) int; unit and cross (m,3) float64 outputs. One pass,
    the same products and differences as the numpy formulation it replaced (bit for bit).
    """
    for f in range(triangles.shape[0]):
        a = triangles[f, 0]
        b = triangles[f, 1]
        c = triangles[f, 2]
        e1x = vertices[b, 0] - vertices[a, 0]
        e1y = vertices[b, 1] - vertices[a, 1]
        e1z = vertices[b, 2] - vertices[a, 2]
        e2x = vertices[c, 0] - vertices[a, 0]
        e2y = vertices[c, 1] - vertices[a, 1]
        e2z = vertices[c, 2] - vertices[a, 2]
        cx = e1y * e2z - e1z * e2y
        cy = e1z * e2x - e1x * e2z
        cz = e1x * e2y - e1y * e2x
        cross[f, 0] = cx
        cross[f, 1] = cy
        cross[f, 2] = cz
        ux, uy, uz, _ = unit_row(cx, cy, cz, 0.0)
        unit[f, 0] = ux
        unit[f, 1] = uy
        unit[f, 2] = uz


@njit(cache=True, nogil=True)
def normalize_rows(vectors, min_length, unit, ok):
    """unit[i], ok[i] = unit_row(*vectors[i], min_length[i]) for every row: (n,3), (n,), (n,3), (n,) bool."""
    for i in range(vectors.shape[0]):
        ux, uy, uz, good = unit_row(vectors[i, 0], vectors[i, 1], vectors[i, 2], min_length[i])
        unit[i, 0] = ux
        unit[i, 1] = uy
        unit[i, 2] = uz
        ok[i] = good


@njit(cache=True, nogil=True)
def signed_volume_sum(vertices, triangles, centre):
    """Six times the signed volume enclosed by the triangles: sum of a . (b x c) over the faces, with
    a, b, c the corners relative to `centre` (3,) (a point near the mesh: no cancellation for meshes
    far from the origin). Summed face by face in order, in one pass without (m,3) gathers."""
    total = 0.0
    for f in range(triangles.shape[0]):
        i = triangles[f, 0]
        j = triangles[f, 1]
        k = triangles[f, 2]
        ax = vertices[i, 0] - centre[0]
        ay = vertices[i, 1] - centre[1]
        az = vertices[i, 2] - centre[2]
        bx = vertices[j, 0] - centre[0]
        by = vertices[j, 1] - centre[1]
        bz = vertices[j, 2] - centre[2]
        cx = vertices[k, 0] - centre[0]
        cy = vertices[k, 1] - centre[1]
        cz = vertices[k, 2] - centre[2]
        total += ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
    return total


@njit(cache=True, nogil=True)
def number_by_first_use(corner_vertex, new_id, order, first_corner, corner_new):
    """Renumber vertices in the order the corners first use them. Returns how many are used.

    corner_vertex (c,) int: the vertex of every corner (in any numbering of n vertices, some of
    which may be unused). Outputs: new_id (n,) int32, set to -1 beforehand by the caller, then the
    new number of every used vertex; order (n,) int64, order[k] the old number of new vertex k;
    first_corner (n,) int64, the first corner of new vertex k; corner_new (c,) int32, the new
    number of every corner's vertex. Only the first (returned count) entries of order and
    first_corner are written.

    One pass where numpy needed a scatter of reversed corner numbers, a stable argsort and three
    gathers (1.3M faces: 0.16 s against about 20 ms here).
    """
    n_new = 0
    for c in range(corner_vertex.shape[0]):
        v = corner_vertex[c]
        k = new_id[v]
        if k < 0:
            k = n_new
            new_id[v] = k
            order[k] = v
            first_corner[k] = c
            n_new += 1
        corner_new[c] = k
    return n_new


@njit(cache=True, nogil=True)
def gather_rows(source, rows, out):
    """out[i] = source[rows[i]] for (n, 3) float64 rows: what numpy's fancy indexing does, without its
    per-row overhead (655k rows of a 1.3M-face mesh: 1.9 ms here, 9.3 ms with numpy, warm)."""
    for i in range(rows.shape[0]):
        r = rows[i]
        out[i, 0] = source[r, 0]
        out[i, 1] = source[r, 1]
        out[i, 2] = source[r, 2]
