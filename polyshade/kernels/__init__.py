"""Numba kernels: everything @njit lives here, and nothing else does.

Kernels take C-contiguous float64/int32 arrays and preallocated outputs, never Python objects, and
never raise for user errors (the Python layer validates first). Each is compiled lazily with
``cache=True`` so a second process loads it from the on-disk cache.
"""
