"""Rendered icospheres against the exact per-pixel ray-cast of the sphere (polyshade.reference).

Issue 2's accuracy contract: the error falls as tessellation rises; at equal tessellation
phong < gouraud < flat; phong at subdivision 5, 512x512, SPEC defaults, eye [0, 0, 3] reaches
at least 60 dB PSNR.
"""
import numpy as np
import pytest

from polyshade.kernels.lighting import pack_lighting
from polyshade.mesh import Mesh
from polyshade.metrics import image_error
from polyshade.pipeline import render_frame
from polyshade.primitives import icosphere
from polyshade.reference import raycast_sphere
from polyshade.scene import load_scene, resolve_camera

SIZE = 512
EYE = [0.0, 0.0, 3.0]


def _scene(mode, size=SIZE):
    return load_scene({"mode": mode, "width": size, "height": size, "camera": {"eye": EYE}})


@pytest.fixture(scope="module")
def truth():
    scene = _scene("phong")
    camera = resolve_camera(scene.camera, np.full(3, -1.0), np.full(3, 1.0))
    material, lights = pack_lighting(scene, np.asarray(camera.eye))
    return raycast_sphere((0.0, 0.0, 0.0), 1.0, camera, SIZE, SIZE, material, lights)


@pytest.fixture(scope="module")
def errors(truth):
    reference, reference_coverage = truth
    table = {}
    for level in (1, 3, 5):
        mesh = Mesh.from_arrays(*icosphere(level))
        for mode in ("flat", "gouraud", "phong"):
            frame = render_frame(mesh, _scene(mode))
            table[level, mode] = image_error(frame.intensity, reference, frame.coverage, reference_coverage)
    return table


def test_error_falls_as_tessellation_rises(errors):
    for mode in ("flat", "gouraud", "phong"):
        maes = [errors[level, mode].mae for level in (1, 3, 5)]
        assert maes[0] > maes[1] > maes[2], (mode, maes)


def test_phong_beats_gouraud_beats_flat(errors):
    for level in (1, 3, 5):
        flat, gouraud, phong = (errors[level, m].mae for m in ("flat", "gouraud", "phong"))
        assert phong < gouraud < flat, (level, phong, gouraud, flat)


def test_phong_subdivision_5_reaches_60_db(errors):
    table = "\n".join(f"ico{lv} {m:8s} {e.summary()}" for (lv, m), e in sorted(errors.items()))
    print("\n" + table)
    assert errors[5, "phong"].psnr >= 60.0, table
