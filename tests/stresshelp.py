"""Shared helpers of the stress suite (tests/test_stress_*.py).

measure(name, value, bound=None, unit="") records a figure a stress case measured, under the test
that is running; tests/stress_report.py collects them and writes docs/stress.md. Outside that script
the records are only kept in memory (and printed with -s), so a plain pytest run is unaffected.
"""
import os

import numpy as np

from polyshade.mesh import Mesh
from polyshade.pipeline import render, render_frame
from polyshade.scene import load_scene

MODES = ("none", "flat", "gouraud", "phong")

# nodeid -> list of (name, value, bound, unit); filled by measure(), read by stress_report.py.
MEASUREMENTS = {}


def current_test():
    """The nodeid of the running test (pytest sets PYTEST_CURRENT_TEST to 'nodeid (phase)')."""
    return os.environ.get("PYTEST_CURRENT_TEST", "?").rsplit(" ", 1)[0]


def measure(name, value, bound=None, unit=""):
    """Record a measured figure of the running test (and its asserted bound, if any)."""
    MEASUREMENTS.setdefault(current_test(), []).append((name, value, bound, unit))
    print(f"[stress] {name} = {value!r}{' ' + unit if unit else ''}"
          f"{'' if bound is None else f' (bound {bound!r})'}")
    return value


def scene(mode="phong", size=(48, 36), **keys):
    return load_scene({"mode": mode, "width": size[0], "height": size[1], **keys})


def mesh(vertices, triangles, **kw):
    return Mesh.from_arrays(np.asarray(vertices, dtype=np.float64), np.asarray(triangles), **kw)


def frame(m, mode="phong", size=(48, 36), threads=None, **keys):
    return render_frame(m, scene(mode, size, **keys), threads=threads)


def image(m, mode="phong", size=(48, 36), **keys):
    return render(m, scene(mode, size, **keys))


def assert_finite_frame(f):
    """No NaN or inf in a frame's intensities (SPEC: no NaN ever reaches an image).

    The quantiser maps NaN to 0, so the check must look at the float intensities, not the uint8 image.
    """
    bad = ~np.isfinite(f.intensity)
    assert not bad.any(), f"{int(bad.any(axis=-1).sum())} pixels with NaN/inf intensity"
    covered_depth = f.depth[f.coverage]
    assert np.all(np.isfinite(covered_depth)), "non-finite depth at a covered pixel"


def max_diff(a, b):
    """Max |a - b| over all values of two uint8 images, in 8-bit units."""
    return int(np.abs(np.asarray(a, np.int32) - np.asarray(b, np.int32)).max())
