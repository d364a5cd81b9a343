"""Stress: illumination. Shininess 0 and 1e4, a light exactly at the surface, light parallel to the
surface (N.L exactly 0), extreme attenuation, out-of-range colours and coefficients (clear SceneError)."""
import numpy as np
import pytest

from polyshade.errors import SceneError
from polyshade.scene import load_scene
from stresshelp import assert_finite_frame, frame, mesh

TRI = mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]], [[0, 1, 2]])
CAM = {"eye": [0.3, 0.3, 2.0], "target": [0.3, 0.3, 0.0], "near": 0.01}
MAT = {"color": [0.8, 0.4, 0.2], "ka": 0.1, "kd": 0.5, "ks": 0.3}


@pytest.mark.parametrize("mode", ["flat", "gouraud", "phong"])
def test_shininess_zero_gives_specular_one(mode):
    """shininess 0: specular = 1 wherever N.L > 0 (SPEC), also where R.V < 0: I = ka c + kd (N.L) c + ks."""
    light = [0.0, 0.6, 0.8]  # N.L = 0.8 for the +z face
    f = frame(TRI, mode, (32, 32), camera=CAM, material={**MAT, "shininess": 0},
              lights=[{"type": "directional", "direction": light}])
    assert_finite_frame(f)
    c = np.array(MAT["color"])
    expected = 0.1 * c + 0.5 * 0.8 * c + 0.3
    assert np.abs(f.intensity[f.coverage] - expected).max() < 1e-12


@pytest.mark.parametrize("mode", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("shininess", [1e4, 1e300])
def test_huge_shininess_is_finite_and_bounded(mode, shininess):
    """shininess 1e4 (and 1e300): finite, specular in [0, ks]."""
    f = frame(TRI, mode, (32, 32), camera=CAM, material={**MAT, "shininess": shininess})
    assert_finite_frame(f)
    c = np.array(MAT["color"])
    assert np.all(f.intensity[f.coverage] <= 0.1 * c + 0.5 * c + 0.3 + 1e-12)


@pytest.mark.parametrize("mode", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("where", [[0.0, 0.0, 0.0], [1.0 / 3, 1.0 / 3, 0.0], [0.5, 0.25, 0.0]],
                         ids=["vertex", "centroid", "on-edge-interior"])
def test_point_light_exactly_at_the_surface(mode, where):
    """A point light on the surface (at a vertex, the flat centroid, a surface point): finite image."""
    f = frame(TRI, mode, (32, 32), camera=CAM, material=MAT, lights=[{"type": "point", "position": where}])
    assert_finite_frame(f)


@pytest.mark.parametrize("mode", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("direction", [[1, 0, 0], [0, -1, 0], [0.6, 0.8, 0.0]])
def test_light_parallel_to_the_surface_adds_nothing(mode, direction):
    """N.L exactly 0: neither diffuse nor specular (SPEC), so I is exactly the ambient term."""
    f = frame(TRI, mode, (32, 32), camera=CAM, material={**MAT, "shininess": 0},
              lights=[{"type": "directional", "direction": direction}])
    ambient = 0.1 * np.array(MAT["color"])
    assert np.array_equal(f.intensity[f.coverage], np.broadcast_to(ambient, (int(f.coverage.sum()), 3)))


# Once failed: the attenuation overflowed to inf and 0 * inf = NaN (fixed: MAX_ATTENUATION).
@pytest.mark.parametrize("mode", ["flat", "gouraud", "phong"])
def test_extreme_attenuation_gives_no_nan(mode):
    """Attenuation [1e-320, 0, 0] (valid: >= 0, not all zero) with a light colour channel 0: finite."""
    f = frame(TRI, mode, (32, 32), camera=CAM, material={"color": [1, 0, 0]},
              lights=[{"type": "point", "position": [0, 0, 0.5], "color": [1, 0, 0],
                       "attenuation": [1e-320, 0, 0]}])
    assert_finite_frame(f)


BAD = [
    ({"material": {"color": [1.5, 0, 0]}}, "material.color"),
    ({"material": {"color": [0, -0.1, 0]}}, "material.color"),
    ({"material": {"ka": -1}}, "material.ka"),
    ({"material": {"kd": float("nan")}}, "material.kd"),
    ({"material": {"ks": float("inf")}}, "material.ks"),
    ({"material": {"shininess": -1}}, "material.shininess"),
    ({"ambient": [2, 0, 0]}, "ambient"),
    ({"background": [0, 0, -1]}, "background"),
    ({"lights": [{"type": "directional", "direction": [1, 0, 0], "color": [1, 1, 1.01]}]}, r"lights\[0\].color"),
    ({"lights": [{"type": "directional", "direction": [0, 0, 0]}]}, r"lights\[0\].direction"),
    ({"lights": [{"type": "point", "position": [0, 0, 1], "attenuation": [-1, 0, 1]}]}, r"lights\[0\].attenuation"),
    ({"lights": [{"type": "point", "position": [0, 0, 1], "attenuation": [0, 0, 0]}]}, r"lights\[0\].attenuation"),
    ({"lights": [{"type": "point", "position": [float("nan"), 0, 1]}]}, r"lights\[0\].position"),
]


@pytest.mark.parametrize("keys,name", BAD, ids=[b[1].replace("\\", "") + str(i) for i, b in enumerate(BAD)])
def test_out_of_range_values_are_a_clear_scene_error(keys, name):
    """Out-of-range colours / coefficients: SceneError, one line, naming the key."""
    with pytest.raises(SceneError, match=name) as info:
        load_scene(keys)
    assert "\n" not in str(info.value)
