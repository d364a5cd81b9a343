"""SPEC's 8-bit output rule, floor(clamp(I, 0, 1) * 255 + 0.5), for the kernels that write 8-bit
pixels (shade, edgewalk) or 8-bit colour tables (lighting)."""
import numpy as np

from .jit import njit


@njit(cache=True)
def quantize_level(value):
    """SPEC's output rule for one value, floor(clamp(I, 0, 1) * 255 + 0.5), as a float64 (0.0 ..
    255.0); NaN gives 0. Without branches: the clamp is two selects and the floor np.floor's, so
    that a loop of it over a run of pixels is SIMD (a branchy scalar floor-and-convert a channel
    took a fifth of the Phong shade)."""
    clamped = value if value > 0.0 else 0.0  # NaN gives 0
    clamped = clamped if clamped < 1.0 else 1.0
    return np.floor(clamped * 255.0 + 0.5)


@njit(cache=True)
def quantize_value(value):
    """quantize_level(value) as a uint8: one pixel's channel."""
    return np.uint8(quantize_level(value))
