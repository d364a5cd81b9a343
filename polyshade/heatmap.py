"""Error heat maps: where two images differ, and by how much (SPEC.md's error figures say how much overall).

A pixel's error is the largest absolute difference of its R, G and B values in 8-bit units, over the
pixels covered in both images. It is drawn on a black-red-yellow-white ramp: black = 0, white = at
least `scale` units (the same scale for every map of a comparison, so that maps can be compared).
Pixels covered in only one of the two images are magenta; pixels covered in neither are dark grey.
"""
import numpy as np

ONLY_ONE = (255, 0, 255)
NEITHER = (40, 40, 40)
# The ramp's stops: t = 0, 1/3, 2/3, 1.
RAMP_STOPS = np.array([[0, 0, 0], [200, 0, 0], [255, 210, 0], [255, 255, 255]], dtype=np.float64)


def error_map(image, reference):
    """(H, W) float64: max over R, G, B of |image - reference| in 8-bit units (uint8 or float inputs)."""
    from .metrics import _as_8bit_rgb

    a = _as_8bit_rgb(image, "image")
    b = _as_8bit_rgb(reference, "reference")
    if a.shape != b.shape:
        raise ValueError(f"image {a.shape[:2]} and reference {b.shape[:2]} differ in size")
    return np.abs(a - b).max(axis=-1).astype(np.float64)


def ramp(t):
    """(..., 3) uint8 colours of t in [0, 1] (clipped) on the black-red-yellow-white ramp."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0) * (len(RAMP_STOPS) - 1)
    low = np.minimum(t.astype(np.int64), len(RAMP_STOPS) - 2)
    frac = (t - low)[..., None]
    return np.floor(RAMP_STOPS[low] * (1 - frac) + RAMP_STOPS[low + 1] * frac + 0.5).astype(np.uint8)


def ramp_table(scale):
    """(256, 3) uint8: the colour of each 8-bit error 0..255, white from `scale` units on (a lookup
    table for uint8 inputs, where indexing beats evaluating the ramp per pixel)."""
    return ramp(np.arange(256) / float(scale))


def heat_image(image, reference, coverage, reference_coverage, scale):
    """(H, W, 3) uint8 heat map of `image` against `reference`; coverage masks (H, W) bool; scale > 0 units."""
    errors = error_map(image, reference)
    cov = np.asarray(coverage, dtype=bool)
    ref_cov = np.asarray(reference_coverage, dtype=bool)
    out = np.empty(errors.shape + (3,), dtype=np.uint8)
    out[...] = NEITHER
    both = cov & ref_cov
    out[both] = ramp(errors[both] / float(scale))
    out[cov ^ ref_cov] = ONLY_ONE
    return out


def legend(width, height=10):
    """(height, width, 3) uint8: the ramp from 0 (left) to the scale (right)."""
    return np.repeat(ramp(np.linspace(0.0, 1.0, width))[None], height, axis=0)
