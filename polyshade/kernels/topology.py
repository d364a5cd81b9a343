"""Mesh topology: which vertices share a position, and whether the surface is closed.

Both ran as numpy sorts (a lexsort of the positions' bits, two sorts of the 3m directed edges):
0.16 s and 0.15 s of a 1.3M-face mesh's 0.86 s of preparation. A hash table and bucketing the
edges by vertex do the same in a few passes. The callers (polyshade/mesh.py) allocate the working arrays:
a cached kernel that allocates imports numba.np.arrayobj when it is loaded (kernels/jit.py).
"""
import numpy as np

from .jit import njit


@njit(cache=True)
def _mix(x):
    """splitmix64's finaliser: every input bit moves every output bit (coordinates on a grid have
    all-zero low bits, which a plain multiply would leave in the table index)."""
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return x


def table_size(n):
    """The slots weld_bits' table needs for n positions: a power of two >= 2n."""
    size = 2
    while size < 2 * n:
        size *= 2
    return size


@njit(cache=True)
def weld_bits(bits, ids, table, first_vertex):
    """ids[v] = the number of the first vertex (in file order) whose bits equal v's, counting only
    such first vertices: 0, 1, 2, ... in order of first appearance. Returns how many there are.

    bits: (n, 3) uint64, the positions' bit patterns (-0.0 already mapped to +0.0 by the caller).
    ids: (n,) int32, written. table: (table_size(n),) int32, all -1: an open-addressing table,
    probed linearly, of the ids. first_vertex: (n,) int32, overwritten: each id's first vertex.
    """
    n = bits.shape[0]
    mask = np.uint64(table.shape[0] - 1)
    n_ids = 0
    for v in range(n):
        a = bits[v, 0]
        b = bits[v, 1]
        c = bits[v, 2]
        slot = _mix(_mix(_mix(a) ^ b) ^ c) & mask
        while True:
            found = table[slot]
            if found < 0:
                table[slot] = n_ids
                first_vertex[n_ids] = v
                ids[v] = n_ids
                n_ids += 1
                break
            u = first_vertex[found]
            if bits[u, 0] == a and bits[u, 1] == b and bits[u, 2] == c:
                ids[v] = found
                break
            slot = (slot + np.uint64(1)) & mask
    return n_ids


@njit(cache=True)
def closed_surface(triangles, start, out_fill, in_fill, out_targets, in_sources, mark):
    """Whether, ignoring degenerate triangles (two equal ids), every directed edge occurs once and
    its reverse occurs too; False when no triangle is left.

    triangles: (m, 3) int32 ids in [0, n). Working arrays: start (n + 1,) int64, all 0; out_fill,
    in_fill (n,) int64; out_targets, in_sources (3m,) int32; mark (n,) int64, all -1.
    The directed edges are bucketed by their first vertex and by their second (two counting
    sorts; a triangle gives each of its corners one edge out and one in, so a vertex has as many
    of each and the buckets share their bounds). Then for each vertex v: its out-edges' targets
    are marked, a target marked twice being an edge used twice in one direction; and every
    in-edge's source must be marked, that is, also be a target. O(edges), with no sort: numba's
    quicksort takes quadratic time on a rotated sorted bucket (a fan's centre: 2.9 s for 200k faces).
    """
    n_ids = mark.shape[0]
    n_edges = 0
    for f in range(triangles.shape[0]):
        a = triangles[f, 0]
        b = triangles[f, 1]
        c = triangles[f, 2]
        if a != b and b != c and a != c:
            start[a + 1] += 1
            start[b + 1] += 1
            start[c + 1] += 1
            n_edges += 3
    if n_edges == 0:
        return False
    for v in range(n_ids):
        start[v + 1] += start[v]
        out_fill[v] = start[v]
        in_fill[v] = start[v]
    for f in range(triangles.shape[0]):
        if triangles[f, 0] != triangles[f, 1] and triangles[f, 1] != triangles[f, 2] and \
                triangles[f, 0] != triangles[f, 2]:
            for k in range(3):
                u = triangles[f, k]
                w = triangles[f, (k + 1) % 3]
                out_targets[out_fill[u]] = w
                out_fill[u] += 1
                in_sources[in_fill[w]] = u
                in_fill[w] += 1
    for v in range(n_ids):
        for i in range(start[v], start[v + 1]):
            w = out_targets[i]
            if mark[w] == v:
                return False  # v -> w twice
            mark[w] = v
        for i in range(start[v], start[v + 1]):
            if mark[in_sources[i]] != v:
                return False  # u -> v without v -> u
    return True
