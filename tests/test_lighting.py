"""The illumination function against values computed by hand from SPEC.md's formula."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from polyshade.kernels.lighting import EVERY_POINT, illuminate, illuminate_points, material_color, pack_lighting

COLOR = (0.9, 0.5, 0.2)


def _scene(lights, reflection="phong", ka=0.2, kd=0.7, ks=0.5, shininess=32.0, ambient=(1.0, 1.0, 1.0)):
    material = SimpleNamespace(color=COLOR, ka=ka, kd=kd, ks=ks, shininess=shininess)
    return SimpleNamespace(material=material, ambient=ambient, reflection=reflection, lights=lights)


def _directional(direction, color=(1.0, 1.0, 1.0)):
    return SimpleNamespace(type="directional", direction=direction, position=None, color=color, attenuation=None)


def _point(position, color=(1.0, 1.0, 1.0), attenuation=None):
    return SimpleNamespace(type="point", direction=None, position=position, color=color, attenuation=attenuation)


def _light(scene, eye, p, n):
    """illuminate() at one point, checked to be the same bits as illuminate_columns (what the
    kernels light with) at that point."""
    from polyshade.kernels.lighting import COLUMNS, W_CR, W_NX, W_PX, W_R, W_ROWS, illuminate_columns

    material, lights = pack_lighting(scene, np.asarray(eye, dtype=np.float64))
    expected = np.array(illuminate(*p, *n, *COLOR, material, lights))
    work = np.zeros(W_ROWS * COLUMNS)
    for k in range(3):
        work[(W_NX + k) * COLUMNS] = n[k]
        work[(W_PX + k) * COLUMNS] = p[k]
        work[(W_CR + k) * COLUMNS] = COLOR[k]
    illuminate_columns(work, 1, material, lights)
    columns = work[[W_R * COLUMNS, (W_R + 1) * COLUMNS, (W_R + 2) * COLUMNS]]
    assert np.array_equal(columns, expected, equal_nan=True)
    return expected


def test_ambient_only_when_the_light_is_behind():
    scene = _scene([_directional((0.0, 0.0, -1.0))])
    got = _light(scene, (0, 0, 5), (0, 0, 0), (0, 0, 1))
    assert np.allclose(got, 0.2 * np.array(COLOR), atol=1e-15)


def test_n_dot_l_exactly_zero_adds_nothing():
    scene = _scene([_directional((1.0, 0.0, 0.0))])
    got = _light(scene, (0, 0, 5), (0, 0, 0), (0, 0, 1))
    assert np.allclose(got, 0.2 * np.array(COLOR), atol=1e-15)


def test_diffuse_term():
    # L at 60 degrees from N: N.L = 0.5. No specular (ks = 0).
    scene = _scene([_directional((math.sqrt(3) / 2, 0.0, 0.5))], ks=0.0)
    got = _light(scene, (0, 0, 5), (0, 0, 0), (0, 0, 1))
    expected = 0.2 * np.array(COLOR) + 0.7 * 0.5 * np.array(COLOR)
    assert np.allclose(got, expected, atol=1e-14)


def test_phong_specular_mirror_direction():
    # L = V = N: R = 2(N.L)N - L = N, R.V = 1, so specular = ks exactly.
    scene = _scene([_directional((0.0, 0.0, 1.0))])
    got = _light(scene, (0, 0, 5), (0, 0, 0), (0, 0, 1))
    expected = 0.2 * np.array(COLOR) + 0.7 * np.array(COLOR) + 0.5
    assert np.allclose(got, expected, atol=1e-14)


def test_phong_and_blinn_differ_as_the_formulas_say():
    # L at 45 degrees in the xz-plane, viewer straight above: N.L = cos 45.
    l = (math.sqrt(0.5), 0.0, math.sqrt(0.5))
    n_dot_l = math.sqrt(0.5)
    r = (2 * n_dot_l * 0 - l[0], 0.0, 2 * n_dot_l * 1 - l[2])   # R = 2(N.L)N - L
    r_dot_v = r[2]                                              # V = +z
    h = np.array(l) + np.array([0, 0, 1.0])
    n_dot_h = h[2] / np.linalg.norm(h)
    base = 0.2 * np.array(COLOR) + 0.7 * n_dot_l * np.array(COLOR)
    phong = _light(_scene([_directional(l)], shininess=8), (0, 0, 5), (0, 0, 0), (0, 0, 1))
    blinn = _light(_scene([_directional(l)], reflection="blinn", shininess=8), (0, 0, 5), (0, 0, 0), (0, 0, 1))
    assert np.allclose(phong, base + 0.5 * max(r_dot_v, 0) ** 8, atol=1e-14)
    assert np.allclose(blinn, base + 0.5 * n_dot_h ** 8, atol=1e-14)
    assert not np.allclose(phong, blinn)


def test_local_viewer():
    # The same point and light seen from two eyes gives different highlights (V depends on P and eye).
    scene = _scene([_directional((0.0, 0.0, 1.0))])
    a = _light(scene, (0, 0, 5), (0, 0, 0), (0, 0, 1))
    b = _light(scene, (3, 0, 4), (0, 0, 0), (0, 0, 1))
    v = np.array([3, 0, 4]) / 5.0
    expected_b = 0.2 * np.array(COLOR) + 0.7 * np.array(COLOR) + 0.5 * v[2] ** 32   # R = N, R.V = 0.8
    assert np.allclose(b, expected_b, atol=1e-14) and not np.allclose(a, b)


def test_point_light_direction_and_attenuation():
    # Light 2 units straight above P: L = N, d = 2, attenuation 1 / (1 + 0.5 d + 0.25 d^2) = 1 / 3.
    scene = _scene([_point((0.0, 0.0, 2.0), color=(1.0, 0.5, 0.25), attenuation=(1.0, 0.5, 0.25))], ks=0.0)
    got = _light(scene, (0, 0, 5), (0, 0, 0), (0, 0, 1))
    expected = 0.2 * np.array(COLOR) + np.array([1.0, 0.5, 0.25]) / 3.0 * 0.7 * np.array(COLOR)
    assert np.allclose(got, expected, atol=1e-14)


def test_point_light_without_attenuation_by_default():
    scene = _scene([_point((0.0, 0.0, 100.0))], ks=0.0)
    got = _light(scene, (0, 0, 5), (0, 0, 0), (0, 0, 1))
    assert np.allclose(got, 0.9 * np.array(COLOR), atol=1e-14)


def test_light_on_the_surface_adds_nothing_and_no_nan():
    scene = _scene([_point((1.0, 2.0, 3.0))])
    got = _light(scene, (0, 0, 5), (1.0, 2.0, 3.0), (0, 0, 1))
    assert np.allclose(got, 0.2 * np.array(COLOR)) and np.isfinite(got).all()


def test_shininess_zero_gives_specular_one_where_lit():
    # R.V < 0 here, yet max(R.V, 0)^0 = 1 (SPEC: specular = 1 wherever N.L > 0).
    l = (math.sqrt(0.5), 0.0, math.sqrt(0.5))
    scene = _scene([_directional(l)], shininess=0.0)
    got = _light(scene, (-5, 0, 0.01), (0, 0, 0), (0, 0, 1))
    expected = 0.2 * np.array(COLOR) + 0.7 * math.sqrt(0.5) * np.array(COLOR) + 0.5
    assert np.allclose(got, expected, atol=1e-12)


def test_several_lights_add_up():
    one = _scene([_directional((0.0, 0.0, 1.0))], ka=0.0)
    two = _scene([_directional((0.0, 0.0, 1.0)), _directional((0.0, 0.0, 1.0), color=(0.5, 0.5, 0.5))], ka=0.0)
    a = _light(one, (0, 0, 5), (0, 0, 0), (0, 0, 1))
    b = _light(two, (0, 0, 5), (0, 0, 0), (0, 0, 1))
    assert np.allclose(b, 1.5 * a, atol=1e-14)


@pytest.mark.parametrize("clamp", [True, False])
def test_illuminate_points_flip_and_clamp(clamp):
    scene = _scene([_directional((0.0, 0.0, 1.0))], ka=0.5, kd=1.0, ks=1.0)
    material, lights = pack_lighting(scene, np.array([0.0, 0.0, 5.0]))
    positions = np.zeros((2, 3))
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    out = np.empty((2, 3))
    illuminate_points(positions, normals, material_color(material), False, material, lights, clamp, EVERY_POINT, out)
    lit = 0.5 * np.array(COLOR) + np.array(COLOR) + 1.0
    assert np.allclose(out[0], np.minimum(lit, 1.0) if clamp else lit)
    assert np.allclose(out[1], 0.5 * np.array(COLOR))
    illuminate_points(positions, normals, material_color(material), True, material, lights, clamp, EVERY_POINT, out)   # two-sided: the other side
    assert np.allclose(out[1], np.minimum(lit, 1.0) if clamp else lit)


def test_per_point_colours_replace_the_material_colour():
    scene = _scene([_directional((0.0, 0.0, 1.0))], ks=0.0)
    material, lights = pack_lighting(scene, np.array([0.0, 0.0, 5.0]))
    positions = np.zeros((2, 3))
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    colors = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 1.0]])
    out = np.empty((2, 3))
    illuminate_points(positions, normals, colors, False, material, lights, False, EVERY_POINT, out)
    assert np.allclose(out, (0.2 + 0.7) * colors)


def test_whole_shininess_by_squaring_matches_pow():
    from polyshade.kernels.lighting import _power

    rng = np.random.default_rng(3)
    for exponent in (1, 2, 3, 7, 32, 100, 256):
        for base in np.concatenate([[0.0, 1.0, 0.5], rng.uniform(0, 1, 50)]):
            expected = math.pow(base, exponent)
            bound = 2 * exponent * 2.0 ** -53 * expected   # each squaring doubles the relative error
            assert abs(_power(base, float(exponent), float(exponent)) - expected) <= bound + 1e-300
    assert _power(0.3, 2.5, 0.0) == math.pow(0.3, 2.5)   # not whole: math.pow itself


def test_packing_marks_whole_shininess_only():
    from polyshade.kernels.lighting import M_POWER_STEPS

    for shininess, steps in ((32.0, 32.0), (256.0, 256.0), (2.5, 0.0), (0.0, 0.0), (257.0, 0.0)):
        material, _ = pack_lighting(_scene([_directional((0.0, 0.0, 1.0))], shininess=shininess), np.zeros(3))
        assert material[M_POWER_STEPS] == steps


# illuminate_columns, the SIMD form every kernel lights with, against illuminate, the model as SPEC
# states it: the same bits for every kind of light, reflection and exponent, and every edge case
# illuminate handles by a branch.
_LIGHT_SETS = {
    "directional": [_directional((0.3, 0.5, 0.8)), _directional((-1.0, 0.2, 0.1), (0.3, 0.2, 0.5)),
                    _directional((1.0, 0.0, 0.0))],
    "point": [_point((1.0, 2.0, 2.0), (0.9, 0.7, 0.4), attenuation=(1.0, 0.1, 0.05)), _point((0.0, 0.0, 0.0))],
    "mixed": [_point((0.5, -1.0, 1.5), (0.8, 0.9, 1.0)), _directional((0.0, 0.0, 1.0), (0.2, 0.2, 0.2))],
}


def _random_points(rng, k):
    positions = rng.normal(size=(k, 3))
    positions[:4] = 0.0                        # on the point light at the origin: zero distance
    positions[4] = (0.0, 0.0, 5.0)             # at the eye: V = 0
    normals = rng.normal(size=(k, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    normals[5] = (0.0, 0.0, 1.0)               # N.L exactly 0 for the directional light (1, 0, 0)
    colors = rng.uniform(0.0, 1.0, size=(k, 3))
    return positions, normals, colors


@pytest.mark.parametrize("lights", sorted(_LIGHT_SETS))
@pytest.mark.parametrize("reflection", ["phong", "blinn"])
@pytest.mark.parametrize("ks, shininess", [(0.5, 32.0), (0.5, 7.5), (0.5, 0.0), (0.5, 256.0), (0.0, 32.0)])
def test_illuminate_columns_gives_illuminate_bits(lights, reflection, ks, shininess):
    from polyshade.kernels.lighting import (COLUMNS, W_CB, W_CG, W_CR, W_NX, W_NY, W_NZ, W_PX, W_PY, W_PZ, W_R,
                                            W_G, W_B, W_ROWS, illuminate_columns)

    scene = _scene(_LIGHT_SETS[lights], reflection=reflection, ks=ks, shininess=shininess)
    eye = np.array([0.0, 0.0, 5.0])
    material, packed = pack_lighting(scene, eye)
    rng = np.random.default_rng(11)
    for m in (1, 5, COLUMNS - 1, COLUMNS):
        positions, normals, colors = _random_points(rng, max(m, 6))
        positions, normals, colors = positions[:m], normals[:m], colors[:m]
        work = np.full(W_ROWS * COLUMNS, np.nan)   # leftovers must not leak into the result
        for rows, values in (((W_NX, W_NY, W_NZ), normals), ((W_PX, W_PY, W_PZ), positions),
                             ((W_CR, W_CG, W_CB), colors)):
            for axis, row in enumerate(rows):
                work[row * COLUMNS:row * COLUMNS + m] = values[:, axis]
        illuminate_columns(work, m, material, packed)
        got = np.stack([work[row * COLUMNS:row * COLUMNS + m] for row in (W_R, W_G, W_B)], axis=1)
        expected = np.array([illuminate(*positions[i], *normals[i], *colors[i], material, packed) for i in range(m)])
        assert np.array_equal(got.view(np.int64), expected.view(np.int64)), (m, np.abs(got - expected).max())


@pytest.mark.parametrize("flip", [False, True])
@pytest.mark.parametrize("clamp", [False, True])
def test_illuminate_points_gives_illuminate_bits(flip, clamp):
    scene = _scene(_LIGHT_SETS["mixed"])
    material, lights = pack_lighting(scene, np.array([0.0, 0.0, 5.0]))
    rng = np.random.default_rng(5)
    k = 1000   # several columns' worth, and a part of its own on two threads
    positions, normals, colors = _random_points(rng, k)
    only = (rng.uniform(size=k) < 0.7).astype(np.uint8)
    for point_colors in (colors, material_color(material)):
        out = np.full((k, 3), -7.0)
        illuminate_points(positions, normals, point_colors, flip, material, lights, clamp, only, out)
        sign = -1.0 if flip else 1.0
        for i in range(k):
            if not only[i]:
                assert (out[i] == -7.0).all()   # left as it was
                continue
            c = point_colors[i if point_colors.shape[0] > 1 else 0]
            expected = np.array(illuminate(*positions[i], *(sign * normals[i]), *c, material, lights))
            if clamp:
                expected = np.minimum(np.maximum(expected, 0.0), 1.0)
            assert np.array_equal(out[i], expected), i


def test_illuminate_points_writes_the_8_bit_levels_of_what_it_lights():
    # Flat frames into 8 bits look their faces' levels up in this table rather than quantising every pixel.
    from polyshade.image import quantize

    scene = _scene(_LIGHT_SETS["mixed"])
    material, lights = pack_lighting(scene, np.array([0.0, 0.0, 5.0]))
    rng = np.random.default_rng(9)
    k = 1000
    positions, normals, colors = _random_points(rng, k)
    colors *= 2.5  # levels clamped at both ends as well as in between
    only = (rng.uniform(size=k) < 0.7).astype(np.uint8)
    out = np.full((k, 3), -7.0)
    levels = np.full((k, 3), 99, np.uint8)
    illuminate_points(positions, normals, colors, False, material, lights, False, only, out, levels)
    lit = only != 0
    assert np.array_equal(levels[lit], quantize(out[lit]))
    assert (levels[~lit] == 99).all()  # left as they were, as out is
    assert {0, 255} <= set(np.unique(levels[lit])) and len(np.unique(levels[lit])) > 50
