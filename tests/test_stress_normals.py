"""Stress: normals. Vertex normals that sum to zero, opposite faces sharing vertices, non-manifold and
inconsistently wound meshes, zero-length and missing file normals: no NaN ever reaches an image."""
import numpy as np
import pytest

from polyshade.primitives import icosphere
from stresshelp import MODES, assert_finite_frame, frame, mesh

CAM = {"eye": [0.3, 0.2, 3.0], "target": [0.3, 0.3, 0.0]}
TRI = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])


def _cases():
    v, t = icosphere(2)
    rng = np.random.default_rng(3)
    flipped = t.copy()
    pick = rng.random(len(t)) < 0.3
    flipped[pick] = flipped[pick][:, [0, 2, 1]]
    fin = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1.0], [0.5, 0.5, -1]])
    return {
        # both sides of one triangle: every vertex normal sums to exactly zero
        "zero-sum": (TRI, [[0, 1, 2], [0, 2, 1]], {}),
        # a fan of opposite faces around a shared vertex
        "opposite-at-vertex": (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0.0]]),
                               [[0, 1, 2], [0, 3, 4], [0, 2, 1], [0, 4, 3]], {}),
        # four faces on one edge (non-manifold)
        "non-manifold-edge": (fin, [[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 0, 5]], {}),
        "inconsistent-winding": (v, flipped, {}),
        "zero-file-normals": (TRI, [[0, 1, 2]], {"file_normals": np.zeros((3, 3))}),
        "tiny-file-normals": (TRI, [[0, 1, 2]], {"file_normals": np.full((3, 3), 1e-200)}),
        "nan-file-normals": (TRI, [[0, 1, 2]], {"file_normals": np.full((3, 3), np.nan)}),
        "opposite-file-normals": (TRI, [[0, 1, 2]], {"file_normals": np.array([[0, 0, 1], [0, 0, -1], [0, 0, 1.0]])}),
    }


CASES = _cases()


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("normals", ["mean", pytest.param("area", marks=pytest.mark.slow),
                                     pytest.param("angle", marks=pytest.mark.slow), "file"])
def test_no_nan_reaches_the_image(case, mode, normals):
    """Every pathological normal case, every mode and normal weighting: finite intensities, something
    drawn, and every shading normal unit length."""
    v, t, kw = CASES[case]
    m = mesh(v, t, **kw)
    if normals == "file" and m.file_normals is None:
        pytest.skip("no file normals")
    camera = CAM if len(v) < 10 else None
    keys = {"normals": normals, "cull": "none"}
    if camera:
        keys["camera"] = camera
    for crease in (None, 30.0):
        f = frame(m, mode, (40, 30), crease_angle=crease, **keys)
        assert_finite_frame(f)
        assert f.coverage.sum() > 0
        s = m.shading(normals, crease, False)
        assert np.allclose(np.linalg.norm(s.normals, axis=1), 1.0)


def test_phong_interpolated_normal_cancelling_to_zero_falls_back():
    """File normals +z and -z on the two ends of an edge: the interpolated normal passes through zero
    inside the triangles; Phong stays finite there (face-normal fallback, SPEC)."""
    v = np.array([[-1, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0.0]])
    n = np.array([[0, 0, 1], [0, 0, -1], [0, 0, 1], [0, 0, 1.0]])
    f = frame(mesh(v, [[0, 3, 1], [0, 1, 2]], file_normals=n), "phong", (64, 64), normals="file",
              camera={"eye": [0, 0, 3]}, cull="none")
    assert_finite_frame(f)
    assert f.coverage.sum() > 500


@pytest.mark.parametrize("scale", [1e-90, 1.0, 1e90])
def test_face_normals_are_scale_invariant(scale):
    """Face normals of a sphere scaled by 1e-90 / 1e90 equal those at scale 1 (to 1e-15): the fix in
    normals._row_lengths (squares used to underflow/overflow to a zero normal)."""
    v, t = icosphere(1)
    ref = mesh(v, t).shading("angle").face_normals
    got = mesh(v * scale, t).shading("angle").face_normals
    assert np.abs(got - ref).max() < 1e-15
    assert np.abs(mesh(v * scale, t).shading("area").normals - mesh(v, t).shading("area").normals).max() < 1e-15
