"""numba.njit for polyshade's kernels, with cache loads that skip Numba's registry import.

Every kernel module imports ``njit`` from here instead of from numba; the decorator is numba's own,
with the same options. The only difference is what happens when a kernel is loaded from the on-disk
cache:

Numba's ``Cache.load_overload`` first calls ``target_context.refresh()``, which imports and
installs every typing and lowering registry Numba has (linalg, random, typed containers, jitclass,
...): 0.15-0.2 s on this machine, the same again as importing numba, in a process whose whole
budget for rendering a 70k-face mesh to a PNG is 0.6 s (issue 8). Rebuilding a cached kernel needs
none of it: the cache holds machine code, and rebuilding it only links that code and wraps its entry
point. What it does need is the runtime's (NRT's) C functions known to the linker, which ``refresh``
arranges by initialising the runtime; here they are linked without compiling the runtime's own
library, which cached code never calls (_link_runtime_helpers). When a load misses (no cache, a
stale one, a new signature), the dispatcher compiles, and Numba's compiler refreshes both contexts
itself before typing anything (initialising the runtime in full), so compiling still sees every
registry.

The change is made per dispatcher (an attribute of its own cache object), never to Numba's classes,
so other Numba code in the same process keeps Numba's behaviour. If this Numba lacks the private
methods used, or a load without the refresh fails, the dispatcher falls back to Numba's own load.
"""

import functools

import numba


def njit(*args, **options):
    """numba.njit(*args, **options); kernels with cache=True load from the cache without a refresh."""
    decorated = numba.njit(*args, **options)
    if args and callable(args[0]):
        return _light_cache_loads(decorated)
    return lambda function: _light_cache_loads(decorated(function))


def _light_cache_loads(dispatcher):
    cache = getattr(dispatcher, "_cache", None)
    numba_load = getattr(cache, "load_overload", None)
    if numba_load is None or not all(hasattr(cache, name) for name in
                                     ("_load_overload", "_guard_against_spurious_io_errors")):
        return dispatcher  # NUMBA_DISABLE_JIT (a plain function), caching off, or another Numba
    cache.load_overload = functools.partial(_load_without_refresh, cache, numba_load)
    return dispatcher


def _load_without_refresh(cache, numba_load, sig, target_context):
    """Cache.load_overload without target_context.refresh(); None on a miss, as Numba's."""
    try:
        _link_runtime_helpers(target_context)
        with cache._guard_against_spurious_io_errors():
            return cache._load_overload(sig, target_context)
    except Exception:
        return numba_load(sig, target_context)


_RUNTIME_HELPERS_LINKED = False
# Symbols every cached kernel's machine code calls (its wrapper unboxes arrays with the first, and
# releases them with the second): checked after linking, before any code that needs them is loaded.
_REQUIRED_HELPERS = ("NRT_adapt_ndarray_from_python", "NRT_MemInfo_call_dtor")


def _link_runtime_helpers(target_context):
    """Make the runtime's C functions known to the JIT linker, which is all a cached kernel needs.

    rtsys.initialize does that and also compiles the runtime's LLVM functions (NRT_incref,
    NRT_decref, ...) into a library of their own: 22-30 ms a process here, a twentieth of a warm
    bunny render. Cached machine code never calls that library: Numba links a copy of it into
    every kernel it compiles (CPUContext.post_lowering), so a kernel's object code has those
    functions inside and only the C helpers outside (nm -u of every PLAN kernel's object). The
    helpers are registered here the way rtsys.initialize registers them; the library is compiled
    when something is compiled (Numba's compiler calls rtsys.initialize itself, first). If the
    helpers cannot be linked so, rtsys.initialize runs as before.
    """
    global _RUNTIME_HELPERS_LINKED
    if _RUNTIME_HELPERS_LINKED:
        return
    from numba.core.runtime import rtsys

    if not getattr(rtsys, "_init", False):
        try:
            import llvmlite.binding as ll
            from numba.core.runtime import _nrt_python

            for py_name, address in _nrt_python.c_helpers.items():
                ll.add_symbol(py_name if py_name.startswith("_") else "NRT_" + py_name, address)
            linked = all(ll.address_of_symbol(name) for name in _REQUIRED_HELPERS)
        except Exception:
            linked = False
        if not linked:
            rtsys.initialize(target_context)
    _RUNTIME_HELPERS_LINKED = True
