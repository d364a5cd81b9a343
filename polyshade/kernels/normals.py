"""Compiled loops of the normal computation that numpy cannot express without O(valence^2) memory.

Both kernels walk the corners of a mesh grouped by welded vertex (CSR layout: the corners of welded
vertex ``w`` are ``group_corners[group_start[w]:group_start[w + 1]]``, in increasing corner order).
A corner is ``3 * face + k`` for corner ``k`` of triangle ``face``. Plain contiguous arrays in and out.
"""

import numpy as np
from numba import njit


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
def welded_vertex_sums(corner_welded, face_normals, corner_weight, n_welded):
    """Per welded vertex, the weighted sum of the normals of the faces around it, in one pass.

    corner_welded (c,) welded vertex id of each corner; face_normals (m,3) unit; corner_weight (c,)
    the weight of corner c's face at that corner. Returns (sums (w,3) float64, weight_sums (w,)
    float64, corner_count (w,) int64). Corners are added in corner order, so the sums are bit for
    bit those of np.bincount(corner_welded, weights=...) over the repeated face normals, without
    the (c,3) temporaries (a third of the preparation time of a 1.3M-face mesh).
    """
    sums = np.zeros((n_welded, 3))
    weight_sums = np.zeros(n_welded)
    corner_count = np.zeros(n_welded, np.int64)
    for c in range(corner_welded.shape[0]):
        v = corner_welded[c]
        f = c // 3
        w = corner_weight[c]
        sums[v, 0] += face_normals[f, 0] * w
        sums[v, 1] += face_normals[f, 1] * w
        sums[v, 2] += face_normals[f, 2] * w
        weight_sums[v] += w
        corner_count[v] += 1
    return sums, weight_sums, corner_count
