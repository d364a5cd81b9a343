"""Work arrays kept from one frame to the next, per calling thread.

A frame's work arrays are tens of megabytes (ico7 at 1920x1080: about 30 MB of vertex, face and
draw-list arrays and the triangle-id buffer; ico8: about 110 MB). Allocated fresh in every frame,
they are page-faulted in again whenever the C allocator has handed them back to the system in
between, which glibc does as soon as the free memory at the top of its heap exceeds its trim
threshold. Whether that happens depends on what else the process has allocated: in a process that
had drawn one OpenGL frame, every ico7 frame took 4,700 page faults and 30 ms instead of 17 ms
(2 threads, 1080p). Reused, they cost no fault after the first frame, whatever the allocator does.

Only arrays that never leave render_frame come from here: a Frame always gets fresh arrays. The
buffers are per calling thread (renders in several threads, as the explorer's server does, never
share one) and are valid until the same thread takes the same name again. `release()` drops the
calling thread's buffers; a thread's buffers go when the thread ends.
"""
import math
import threading

import numpy as np

_local = threading.local()

# A buffer grows to the size asked for plus this fraction, so that sizes which creep up from frame
# to frame (a turntable's draw list) do not reallocate every frame; one more than SHRINK_FACTOR
# times the size asked for (plus SMALL) is reallocated smaller, so that a big mesh's buffers are not
# kept for a small one.
GROWTH = 0.125
SHRINK_FACTOR = 4
SMALL = 4096  # elements: a buffer this small is never reallocated smaller


def _pools():
    """(work arrays, ranges) of the calling thread: {name: flat buffer}."""
    pools = getattr(_local, "pools", None)
    if pools is None:
        pools = _local.pools = ({}, {})
    return pools


def take(name, shape, dtype=np.float64):
    """An uninitialised C-contiguous array of `shape` and `dtype` (as np.empty would give): the
    calling thread's buffer called `name`, reallocated only when it is too small or far too big.

    Its contents are whatever the previous frame left there. Valid until this thread takes `name`
    again; never hand it out of the frame.
    """
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(int(n) for n in shape)
    dtype = np.dtype(dtype)
    size = math.prod(shape)
    arrays = _pools()[0]
    buffer = _kept(arrays, name, size, dtype)
    if buffer is None:
        buffer = arrays[name] = np.empty(size + int(size * GROWTH), dtype)
    return buffer[:size].reshape(shape)


def take_range(name, n, dtype=np.int32):
    """(n,) array holding 0, 1, ..., n - 1, kept like take()'s buffers (only a larger n refills it).

    Callers must not write into it (it is left writeable: kernels are compiled for writeable
    int32 arrays, and a read-only one would compile a second signature)."""
    ranges = _pools()[1]
    numbers = _kept(ranges, name, n, np.dtype(dtype))
    if numbers is None:
        numbers = ranges[name] = np.arange(n + int(n * GROWTH), dtype=dtype)
    return numbers[:n]


def _kept(buffers, name, size, dtype):
    """buffers[name] if it can serve `size` elements of `dtype`, else None."""
    buffer = buffers.get(name)
    if buffer is None or buffer.dtype != dtype or not size <= buffer.size <= SHRINK_FACTOR * size + SMALL:
        return None
    return buffer


def held_bytes():
    """Bytes of buffers the calling thread holds."""
    return sum(buffer.nbytes for buffers in _pools() for buffer in buffers.values())


def release():
    """Drop the calling thread's buffers (the next frame allocates them again)."""
    for buffers in _pools():
        buffers.clear()
