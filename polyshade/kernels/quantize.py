"""SPEC's 8-bit output rule, floor(clamp(I, 0, 1) * 255 + 0.5), for the kernels that write 8-bit
pixels (shade, edgewalk) or 8-bit colour tables (lighting)."""
import math

import numpy as np

from .jit import njit


@njit(cache=True)
def quantize_value(value):
    """SPEC's output rule for one value: floor(clamp(I, 0, 1) * 255 + 0.5); NaN gives 0."""
    if not value > 0.0:
        return np.uint8(0)
    if value >= 1.0:
        return np.uint8(255)
    return np.uint8(math.floor(value * 255.0 + 0.5))


@njit(cache=True)
def quantize_level(value):
    """quantize_value(value) as a float64 (0.0 .. 255.0), without branches: the clamp is two
    selects and the floor np.floor's, so that a loop of it over a run of pixels is SIMD (one
    quantize_value a channel, with its branches and scalar floor-and-convert, took a fifth of
    the Phong shade). The same operations on the same values: the same level."""
    clamped = value if value > 0.0 else 0.0  # NaN gives 0
    clamped = clamped if clamped < 1.0 else 1.0
    return np.floor(clamped * 255.0 + 0.5)
