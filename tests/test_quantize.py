"""The kernels' 8-bit output rule (kernels/quantize.py) against polyshade.image.quantize, SPEC's rule
in numpy: every level's edges, out-of-range values, NaN and infinities."""
import numpy as np
import pytest

from polyshade.image import quantize
from polyshade.kernels.jit import njit
from polyshade.kernels.quantize import quantize_level, quantize_value


@njit(cache=False)
def _both(values, by_value, by_level):
    for i in range(values.shape[0]):
        by_value[i] = quantize_value(values[i])
        by_level[i] = np.uint8(quantize_level(values[i]))


def _edge_cases():
    level = np.arange(256, dtype=np.float64)
    edges = np.concatenate([(level + 0.5) / 255.0, (level - 0.5) / 255.0, level / 255.0])
    special = [np.nan, -np.nan, np.inf, -np.inf, 0.0, -0.0, 1.0, np.nextafter(1.0, 0.0), np.nextafter(1.0, 2.0),
               5e-324, -5e-324, 1e308, -1e308]
    return np.concatenate([edges, np.nextafter(edges, 2.0), np.nextafter(edges, -2.0), special])


@pytest.mark.parametrize("values", [_edge_cases(), np.random.default_rng(7).random(200_000) * 1.6 - 0.3],
                         ids=["edges", "random"])
def test_quantize_value_and_quantize_level_follow_the_output_rule(values):
    by_value = np.empty(values.shape, np.uint8)
    by_level = np.empty(values.shape, np.uint8)
    _both(values, by_value, by_level)
    expected = quantize(values)
    assert np.array_equal(by_value, expected)
    assert np.array_equal(by_level, expected)


def test_quantize_level_is_a_whole_number_in_range():
    values = _edge_cases()
    levels = np.array([quantize_level(v) for v in values])
    assert levels.dtype == np.float64
    assert np.array_equal(levels, np.floor(levels)) and levels.min() == 0.0 and levels.max() == 255.0
