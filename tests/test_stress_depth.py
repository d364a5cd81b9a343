"""Stress: depth. Coplanar and nearly coplanar overlaps, near/far ratios up to 1e7, ties: the first
drawn triangle wins (SPEC, strict less-than) and the result is deterministic."""
import numpy as np
import pytest

from stresshelp import assert_finite_frame, frame, image, measure, mesh

SIZE = (48, 36)
CAM = {"eye": [0.0, 0.0, 3.0], "target": [0.0, 0.0, 0.0], "near": 0.5, "far": 10.0}
QUAD = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0.0]])


def _two_quads(offset=0.0, order=(0, 1)):
    """Two coplanar (or offset towards the camera) quads with different file normals (so that the
    winner shows in Phong shading): quad 0 normal +z, quad 1 tilted."""
    normals = [np.tile([0.0, 0.0, 1.0], (4, 1)), np.tile([0.6, 0.0, 0.8], (4, 1))]
    verts, tris, ns = [], [], []
    for k, q in enumerate(order):
        v = QUAD + [0, 0, offset * q]
        verts.append(v)
        ns.append(normals[q])
        base = 4 * k
        tris += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return mesh(np.vstack(verts), tris, file_normals=np.vstack(ns))


def _single(q, offset=0.0):
    normals = [np.tile([0.0, 0.0, 1.0], (4, 1)), np.tile([0.6, 0.0, 0.8], (4, 1))]
    return mesh(QUAD + [0, 0, offset * q], [[0, 1, 2], [0, 2, 3]], file_normals=normals[q])


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
@pytest.mark.parametrize("mode", ["gouraud", "phong"])
def test_coplanar_tie_first_drawn_wins(order, mode):
    """Two coplanar quads: the image is exactly the first-drawn quad's alone, and identical in 3 runs."""
    keys = dict(normals="file", camera=CAM, cull="none")
    img = image(_two_quads(0.0, order), mode, SIZE, **keys)
    assert np.array_equal(img, image(_single(order[0]), mode, SIZE, **keys))
    assert not np.array_equal(img, image(_single(order[1]), mode, SIZE, **keys))
    for _ in range(2):
        assert np.array_equal(img, image(_two_quads(0.0, order), mode, SIZE, **keys))


@pytest.mark.parametrize("offset", [1e-3, 1e-6, 1e-9])
def test_nearly_coplanar_nearer_wins_everywhere(offset):
    """Quad 1 drawn second and `offset` nearer the camera (z = offset): it wins at every pixel
    (float64 depth resolves 1e-9 at distance 3 with near/far 0.5/10)."""
    keys = dict(normals="file", camera=CAM, cull="none")
    img = image(_two_quads(offset, (0, 1)), "phong", SIZE, **keys)
    ref = image(_single(1, offset), "phong", SIZE, **keys)
    wrong = int((img != ref).any(axis=-1).sum())
    measure(f"nearly coplanar, offset {offset:g}: pixels where the farther quad shows", wrong, 0)
    assert wrong == 0


@pytest.mark.parametrize("ratio", [1e3, 1e5, 1e7])
def test_near_far_ratio_depth_order(ratio):
    """near/far up to 1e-7: two planes at distance 100 and 100.5 (far = near * ratio, near = 1e-3 * ...):
    the nearer one wins at every pixel, depth is finite, within [-1, 1], and increases with distance."""
    near = 1.0 if ratio <= 1e3 else 1e-2
    far = near * ratio
    d = min(100.0, far / 2)
    back = mesh(np.array([[-1e3, -1e3, -d * 1.005], [1e3, -1e3, -d * 1.005], [0, 1e3, -d * 1.005]]), [[0, 1, 2]])
    both = mesh(np.array([[-1e3, -1e3, -d * 1.005], [1e3, -1e3, -d * 1.005], [0, 1e3, -d * 1.005],
                          [-1e3, -1e3, -d], [1e3, -1e3, -d], [0, 1e3, -d]]), [[0, 1, 2], [3, 4, 5]])
    cam = {"eye": [0, 0, 0], "target": [0, 0, -1], "near": near, "far": far}
    fb = frame(back, "flat", SIZE, camera=cam, cull="none")
    f = frame(both, "flat", SIZE, camera=cam, cull="none")
    assert_finite_frame(f)
    assert f.coverage.all()
    assert np.all(f.depth < fb.depth), "the farther plane won somewhere"
    gap = float((fb.depth - f.depth).min())
    measure(f"near/far 1/{ratio:g}: min z_ndc gap between planes 0.5% apart", gap)
    assert np.all(np.abs(f.depth) <= 1.0)
