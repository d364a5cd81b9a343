"""Arrays kept from one frame to the next, per calling thread.

A frame's work arrays are tens of megabytes (ico7 at 1920x1080: about 30 MB of vertex, face and
draw-list arrays and the triangle-id buffer; ico8: about 110 MB). Allocated fresh in every frame,
they are page-faulted in again whenever the C allocator has handed them back to the system in
between, which glibc does as soon as the free memory at the top of its heap exceeds its trim
threshold. Whether that happens depends on what else the process has allocated: in a process that
had drawn one OpenGL frame, every ico7 frame took 4,700 page faults and 30 ms instead of 17 ms
(2 threads, 1080p). Reused, they cost no fault after the first frame, whatever the allocator does.

Two kinds:

- take() / take_range(): work arrays that never leave render_frame, valid until the same thread
  takes the same name again;
- take_output(): the arrays a Frame hands out (depth, the image, the normal output). A buffer is reused only
  when nothing outside this module references it any more (no Frame, no view of it is alive), so a
  frame the caller keeps is never written to; up to OUTPUT_BUFFERS of them a name, so that a
  caller keeping the last two frames while it renders the next (the thread benchmark keeps one of
  each thread count to compare their images) still reuses memory. Fresh ones cost
  most at large sizes: glibc maps every block over 32 MB afresh, so at 3840x2160 the 66 MB depth
  buffer was mapped and zeroed in every frame (ico6 Gouraud, one thread: 59-61 -> 50-52 ms a
  frame with the buffers reused; at 1080p no difference was measured).

The buffers are per calling thread (renders in several threads, as the explorer's server does,
never share one). `release()` drops the calling thread's buffers; a thread's buffers go when the
thread ends.
"""
import math
import sys
import threading

import numpy as np

_local = threading.local()

# A buffer grows to the size asked for plus this fraction, so that sizes which creep up from frame
# to frame (a turntable's draw list) do not reallocate every frame. It never shrinks: a thread
# keeps the buffers of the largest frame it rendered until release(). Reallocating smaller ones
# for small frames (a buffer over four times the size asked for) made a process that renders big
# and small meshes in turn fault the big ones in again every time: the accuracy benchmark's
# round-robin over icospheres 0-7 timed ico7 Phong at 37 ms a frame instead of 26.
GROWTH = 0.125
# Three: with two, a caller keeping two frames got fresh buffers every frame (ico6 flat at
# 3840x2160, 1 and 2 threads alternated, both kept: 53.7-63.4 / 29.6-43.9 ms a frame against
# 47.9-49.3 / 26.3-29.3 ms with three, /tmp/p11/thr2.py). Free buffers held after the frames are
# dropped: at most three sets of the largest frame's outputs.
OUTPUT_BUFFERS = 3


def _pools():
    """(work arrays, ranges, outputs) of the calling thread: {name: flat buffer}, and for outputs
    {name: [flat buffer, ...]}."""
    pools = getattr(_local, "pools", None)
    if pools is None:
        pools = _local.pools = ({}, {}, {})
    return pools


def take(name, shape, dtype=np.float64):
    """An uninitialised C-contiguous array of `shape` and `dtype` (as np.empty would give): the
    calling thread's buffer called `name`, reallocated only when it is too small.

    Its contents are whatever the previous frame left there. Valid until this thread takes `name`
    again; never hand it out of the frame.
    """
    shape, size, dtype = _normalised(shape, dtype)
    arrays = _pools()[0]
    buffer = arrays.get(name)
    if buffer is None or not _fits(buffer, size, dtype):
        buffer = arrays[name] = np.empty(size + int(size * GROWTH), dtype)
    return buffer[:size].reshape(shape)


def take_range(name, n, dtype=np.int32):
    """(n,) array holding 0, 1, ..., n - 1, kept like take()'s buffers (only a larger n refills it).

    Callers must not write into it (it is left writeable: kernels are compiled for writeable
    int32 arrays, and a read-only one would compile a second signature)."""
    dtype = np.dtype(dtype)
    ranges = _pools()[1]
    numbers = ranges.get(name)
    if numbers is None or not _fits(numbers, n, dtype):
        numbers = ranges[name] = np.arange(n + int(n * GROWTH), dtype=dtype)
    return numbers[:n]


def take_output(name, shape, dtype=np.float64):
    """An uninitialised C-contiguous array of `shape` and `dtype` that may be handed out of the frame:
    one of the calling thread's `name` buffers that nothing else references any more (no array
    that views it is alive anywhere), else a new one. The caller must write every element."""
    shape, size, dtype = _normalised(shape, dtype)
    ring = _pools()[2].setdefault(name, [])
    # A free buffer has two references: the ring's, and getrefcount's argument. Every view of it
    # (the Frame's array, and any array made from that) holds one more.
    free = [i for i in range(len(ring)) if sys.getrefcount(ring[i]) == 2]
    for i in free:
        if _fits(ring[i], size, dtype):
            return ring[i][:size].reshape(shape)
    if len(ring) >= OUTPUT_BUFFERS:
        del ring[free[0] if free else 0]  # a free one of another size, else the oldest (its holders keep it)
    ring.append(np.empty(size + int(size * GROWTH), dtype))
    return ring[-1][:size].reshape(shape)


def _normalised(shape, dtype):
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(int(n) for n in shape)
    return shape, math.prod(shape), np.dtype(dtype)


def _fits(buffer, size, dtype):
    """Whether `buffer` can serve `size` elements of `dtype`."""
    return buffer.dtype == dtype and size <= buffer.size


def held_bytes():
    """Bytes of buffers the calling thread holds."""
    arrays, ranges, outputs = _pools()
    return (sum(b.nbytes for b in arrays.values()) + sum(b.nbytes for b in ranges.values())
            + sum(b.nbytes for ring in outputs.values() for b in ring))


def release():
    """Drop the calling thread's buffers (the next frame allocates them again)."""
    for buffers in _pools():
        buffers.clear()
