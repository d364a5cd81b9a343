"""Numba kernels: everything @njit lives here, and nothing else does.

Kernels take C-contiguous float64/int32 arrays and preallocated outputs, never Python objects, and
never raise for user errors (the Python layer validates first). Each is compiled lazily with
``cache=True`` so a second process loads it from the on-disk cache.

Numba invalidates a cached kernel only when its own source file changes, not when a function it
inlines from another file does (shade.phong_rows inlines lighting.illuminate_columns): after an edit
of lighting.py the cached Phong shade would keep the old lighting. So on import the sources of this package
are hashed together, and when the hash differs from the one the cache was built with, the cache
files are dropped and rebuilt on first use.
"""
import hashlib
import os

_HERE = os.path.dirname(os.path.abspath(__file__))


def _drop_stale_cache():
    if os.environ.get("NUMBA_CACHE_DIR"):
        return  # a cache of its own: the user manages it
    cache = os.path.join(_HERE, "__pycache__")
    digest = hashlib.sha256()
    for name in sorted(os.listdir(_HERE)):
        if name.endswith(".py"):
            with open(os.path.join(_HERE, name), "rb") as source:
                digest.update(name.encode() + b"\0" + source.read())
    stamp = os.path.join(cache, "polyshade-kernels.sha256")
    try:
        with open(stamp) as f:
            if f.read() == digest.hexdigest():
                return
    except OSError:
        pass
    try:
        os.makedirs(cache, exist_ok=True)
        for name in os.listdir(cache):
            if name.endswith((".nbi", ".nbc")):
                os.unlink(os.path.join(cache, name))
        with open(stamp, "w") as f:
            f.write(digest.hexdigest())
    except OSError:
        pass  # a read-only install: its cache (if any) was built from these very files


_drop_stale_cache()


def cache_is_warm():
    """Whether the edge walker's compiled code is in Numba's on-disk cache (so a render will load
    kernels rather than compile them). A guess for messages only; False when it cannot tell."""
    cache = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(_HERE, "__pycache__")
    for _root, _dirs, files in os.walk(cache):
        if any(name.startswith("edgewalk.raster_rows") and name.endswith(".nbi") for name in files):
            return True
    return False
