"""Indices read from arrays, given to Numba as unsigned so that it does not wrap them.

Numba indexes like Python: a signed index below zero counts from the end, so every load or store
through a signed index it cannot prove non-negative gets a compare, a select and an add (the
"wrap-around"). A loop counter from 0 is proved non-negative; an index read from an array (a
triangle's corner, a draw-list entry, a binned triangle) is not, and the kernels gather through
such indices all the time: the triangle classifier reads 9 values a face through its corners, the
edge walker about 20 a triangle. Numba never wraps an unsigned index (it has no negative values),
so `unsigned(i)` drops the wrap-around and changes nothing else: every index handed to it is a
valid row, at least 0 (the meshes' indices are checked when they are loaded; the pipeline writes
the rest). ico7 at 1080p, one thread, 40 frames alternated in one process, two runs: a Gouraud
frame takes 0.94-0.95 of the time it took with signed indices (minima: raster 14.1-14.7 -> 13.6-13.7
ms, cull-and-clip stage 3.4 -> 2.9-3.2 ms), a Phong frame 0.96.

Use it for indexing only: in Numba, arithmetic mixing uint64 and int64 is float64.
"""
import numpy as np

from .jit import njit


@njit(cache=True)
def unsigned(index):
    """`index`, a non-negative integer, as uint64 (an index Numba does not wrap)."""
    return np.uint64(index)
