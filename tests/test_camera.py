"""camera.py: the look-at matrix's cross products are np.cross's, bit for bit."""
import itertools

import numpy as np
import pytest

from polyshade.camera import _cross, look_at

SPECIAL = np.array([0.0, -0.0, 1.0, -1.0, 0.1, -3.5, 1e-310, -1e300, np.inf, -np.inf, np.nan])


def _same_bits(a, b):
    """Equal values, signs of zeros included, and NaN where the other has NaN."""
    return np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a), np.signbit(b))


def test_cross_is_numpys_on_random_vectors():
    rng = np.random.default_rng(8)
    for _ in range(20000):
        a = rng.standard_normal(3) * 10.0 ** rng.uniform(-30, 30, 3)
        b = rng.standard_normal(3) * 10.0 ** rng.uniform(-30, 30, 3)
        assert _same_bits(_cross(a, b), np.cross(a, b)), (a, b)


def test_cross_is_numpys_on_zeros_infinities_and_nan():
    rng = np.random.default_rng(9)
    with np.errstate(invalid="ignore", over="ignore"):
        for _ in range(20000):
            a, b = rng.choice(SPECIAL, 3), rng.choice(SPECIAL, 3)
            assert _same_bits(_cross(a, b), np.cross(a, b)), (a, b)


def _look_at_with_np_cross(eye, target, up):
    """look_at as it was written with np.cross (the reference the images were made with)."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward = forward / float(np.linalg.norm(forward))
    side = np.cross(forward, np.asarray(up, dtype=np.float64))
    side = side / float(np.linalg.norm(side))
    true_up = np.cross(side, forward)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = side, true_up, -forward
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def _cameras():
    """Eyes, targets and ups, without those whose up lies along the view direction."""
    for eye, target, up in itertools.product(
            ([0, 0, 3], [2.5, -1.25, 7.0], [1e-3, 2e-3, -5e-3], [-40.0, 13.0, 0.5]),
            ([0, 0, 0], [0.3, 0.1, -0.2]),
            ([0, 1, 0], [0, 0, 1], [0.2, 0.9, -0.1])):
        if np.linalg.norm(np.cross(np.subtract(target, eye), up)) > 1e-9:
            yield eye, target, up


@pytest.mark.parametrize("eye, target, up", list(_cameras()))
def test_look_at_matrix_is_unchanged(eye, target, up):
    assert np.array_equal(look_at(eye, target, up), _look_at_with_np_cross(eye, target, up))


def test_look_at_still_refuses_an_up_along_the_view_direction():
    with pytest.raises(ValueError, match="no direction"):
        look_at([0, 0, 3], [0, 0, 0], [0, 0, 1])
