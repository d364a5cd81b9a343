"""polyshade.kernels.jit: cached kernels load without Numba's registry refresh, and still work."""
import functools
import os
import subprocess
import sys
import textwrap

import pytest

import polyshade
from polyshade.kernels import edgewalk, jit, normals

# The folder holding the polyshade package under test, first on the subprocesses' path.
PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(polyshade.__file__)))

# A kernel module of its own, so that the test controls its cache. np.empty needs the runtime
# (NRT), which the light load must still initialise; the loop is there to be machine code.
KERNEL_MODULE = textwrap.dedent('''
    import numpy as np
    from polyshade.kernels.jit import njit

    @njit(cache=True)
    def squares(n):
        out = np.empty(n, dtype=np.float64)
        for i in range(n):
            out[i] = i * i
        return out
''')

PROBE = textwrap.dedent('''
    import sys
    import probe_kernel
    from numba.core import base
    refreshed = []
    original = base.BaseContext.refresh
    def counting_refresh(self):
        refreshed.append(1)
        return original(self)
    base.BaseContext.refresh = counting_refresh
    values = probe_kernel.squares(5)
    from numba.core.runtime import rtsys
    print(values.tolist(), len(refreshed), probe_kernel.squares.stats.cache_hits and 1 or 0,
          probe_kernel.squares.stats.cache_misses and 1 or 0, int(rtsys._init))
''')


def _probe(tmp_path, cache_dir):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir), PYTHONPATH=os.pathsep.join(
        [str(tmp_path), PACKAGE_ROOT]
        + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    env.pop("NUMBA_DISABLE_JIT", None)
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    values, refreshes, hit, miss, runtime_compiled = done.stdout.strip().rsplit(" ", 4)
    return values, int(refreshes), int(hit), int(miss), int(runtime_compiled)


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="needs the JIT")
def test_a_cached_kernel_loads_without_a_refresh_and_a_miss_still_compiles(tmp_path):
    (tmp_path / "probe_kernel.py").write_text(KERNEL_MODULE)
    cache_dir = tmp_path / "cache"
    # First process: nothing cached, so it compiles, and Numba's compiler refreshes the contexts
    # and compiles the runtime's own library.
    values, refreshes, hit, miss, runtime_compiled = _probe(tmp_path, cache_dir)
    assert values == "[0.0, 1.0, 4.0, 9.0, 16.0]"
    assert (hit, miss) == (0, 1) and refreshes >= 1 and runtime_compiled == 1
    # Second process: loaded from the cache, with no refresh at all, the runtime's C helpers linked
    # but its library not compiled (_link_runtime_helpers), and the same result: np.empty and the
    # returned array go through those helpers.
    values, refreshes, hit, miss, runtime_compiled = _probe(tmp_path, cache_dir)
    assert values == "[0.0, 1.0, 4.0, 9.0, 16.0]"
    assert (hit, miss) == (1, 0) and refreshes == 0 and runtime_compiled == 0


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="needs the JIT")
def test_the_kernels_use_the_light_load():
    for kernel in (edgewalk.raster_rows, normals.face_normals):
        assert isinstance(kernel._cache.load_overload, functools.partial)
        assert kernel._cache.load_overload.func is jit._load_without_refresh


def test_a_cache_without_the_private_methods_is_left_to_numba():
    class OtherCache:
        def load_overload(self, sig, target_context):
            return "numba's"

    class Dispatcher:
        _cache = OtherCache()

    dispatcher = Dispatcher()
    assert jit._light_cache_loads(dispatcher) is dispatcher
    assert dispatcher._cache.load_overload(None, None) == "numba's"


def test_a_failing_light_load_falls_back_to_numbas():
    class BrokenCache:
        def _guard_against_spurious_io_errors(self):
            raise RuntimeError("not like this Numba")

        def _load_overload(self, sig, target_context):
            raise AssertionError("unreachable")

    calls = []
    result = jit._load_without_refresh(BrokenCache(), lambda sig, ctx: calls.append(sig) or "loaded",
                                       "sig", _FakeContext())
    assert result == "loaded" and calls == ["sig"]


class _FakeContext:
    pass


WARM_RENDER = textwrap.dedent('''
    import sys
    import polyshade
    from polyshade.primitives import icosphere
    vertices, triangles = icosphere(2)
    mesh = polyshade.Mesh.from_arrays(vertices, triangles)
    for mode in ("gouraud", "phong"):
        polyshade.render(mesh, polyshade.load_scene({"mode": mode, "width": 64, "height": 48}))
    from numba.core.runtime import rtsys
    print(" ".join(name for name in ("numba.np.linalg", "numba.np.arrayobj", "numba.np.random.generator_core")
                   if name in sys.modules) + (" the runtime library compiled" if rtsys._init else ""))
''')


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="needs the JIT")
def test_a_warm_render_imports_none_of_numbas_heavy_registries():
    # What the warm process budget (issue 8) depends on: a refresh imports numba.np.linalg and the
    # random generators; a kernel that calls np.empty makes its cache load import numba.np.arrayobj
    # (36 ms). The first run may compile (and so import them all); the second must load only.
    env = dict(os.environ)
    env.pop("NUMBA_DISABLE_JIT", None)
    env["PYTHONPATH"] = os.pathsep.join([PACKAGE_ROOT]
                                        + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    for _ in range(2):
        done = subprocess.run([sys.executable, "-c", WARM_RENDER], env=env, capture_output=True, text=True,
                              timeout=600)
        assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == ""
