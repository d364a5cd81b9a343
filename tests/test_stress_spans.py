"""Stress: long spans. Incremental interpolation across 8192- and 16384-pixel spans against direct
evaluation of the plane equations: max deviation of depth, Gouraud intensity and Phong normal."""
import numpy as np
import pytest

from rasterhelp import barycentric_at_centres, raster
from stresshelp import measure


def _span_triangle(span):
    return np.array([(0.0, -0.1), (span + 0.3, 0.52), (-0.2, 2.6)])


@pytest.mark.parametrize("span", [8192, pytest.param(16384, marks=pytest.mark.slow)])
@pytest.mark.parametrize("perspective", [True, False])
def test_long_span_depth_intensity_normal(span, perspective):
    """One span of `span` pixels: depth within 1e-12 of z(barycentric), Gouraud RGB within 1e-9 (8-bit:
    far below 1/255), and the renormalised Phong normal's direction within 1e-9 rad of the exact one."""
    xy = _span_triangle(span)
    width, height = span, 2
    z = np.array([-0.999, 0.999, 0.3])
    inv_w = np.array([1.0, 1e-3, 0.5]) if perspective else np.ones(3)
    rgb = np.array([[0.0, 1.0, 0.2], [1.0, 0.0, 0.9], [0.5, 0.5, 0.5]])
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.7071, 0.7071]])
    positions = np.array([[-1e3, 0, 0], [1e3, 5, -7], [0, 1e3, 2]])
    channels = np.hstack([rgb, normals, positions])
    depth, tri_id, gbuf, _ = raster(xy, [[0, 1, 2]], width, height, z=z, inv_w=inv_w, channels=channels,
                                    perspective=perspective)
    covered = tri_id >= 0
    assert covered[0].sum() > 0.9 * span
    lam = barycentric_at_centres(xy, width, height)[covered]
    w = lam * inv_w
    exact = w @ channels / w.sum(axis=1, keepdims=True)
    got = gbuf[covered]
    depth_dev = float(np.abs(depth[covered] - lam @ z).max())
    rgb_dev = float(np.abs(got[:, :3] - exact[:, :3]).max())
    n_got = got[:, 3:6] / np.linalg.norm(got[:, 3:6], axis=1, keepdims=True)
    n_exact = exact[:, 3:6] / np.linalg.norm(exact[:, 3:6], axis=1, keepdims=True)
    angle_dev = float(np.arccos(np.clip((n_got * n_exact).sum(axis=1), -1, 1)).max())
    cross = np.linalg.norm(np.cross(n_got, n_exact), axis=1)
    angle_dev = max(angle_dev if angle_dev > 1e-7 else 0.0, float(cross.max()))
    pos_dev = float(np.abs(got[:, 6:] - exact[:, 6:]).max() / np.abs(positions).max())
    tag = f"span {span} {'perspective' if perspective else 'screen-space'}"
    measure(f"{tag}: max depth deviation", depth_dev, 1e-12)
    measure(f"{tag}: max Gouraud intensity deviation", rgb_dev, 1e-9)
    measure(f"{tag}: max Phong normal direction deviation", angle_dev, 1e-9, "rad")
    measure(f"{tag}: max position deviation / range", pos_dev, 1e-9)
    assert depth_dev <= 1e-12
    assert rgb_dev <= 1e-9
    assert angle_dev <= 1e-9
    assert pos_dev <= 1e-9
