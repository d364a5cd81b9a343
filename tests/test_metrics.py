"""polyshade.metrics: SPEC's quantisation and error figures."""
import math

import numpy as np
import pytest

from polyshade.metrics import (ImageError, highlight_error, highlight_mask, image_error,
                               mach_band_measure, quantize)


def random_image(seed, shape=(20, 30, 3)):
    return np.random.default_rng(seed).integers(0, 256, size=shape, dtype=np.uint8)


def test_quantize_rule():
    values = np.array([-1.0, 0.0, 0.4 / 255, 0.5 / 255, 0.6 / 255, 254.5 / 255, 0.999, 1.0, 7.0, np.nan, np.inf])
    assert quantize(values).tolist() == [0, 0, 0, 1, 1, 255, 255, 255, 255, 0, 255]
    assert quantize(values).dtype == np.uint8


def test_quantize_halves_round_up_everywhere():
    k = np.arange(255)
    halves = (k + 0.5) / 255.0
    # (k + 0.5) / 255 * 255 can land just below k + 0.5 in floating point: SPEC allows 1 unit there,
    # but the exact halves that round-trip must round up.
    exact = halves * 255.0 == k + 0.5
    assert exact.sum() > 200
    assert np.array_equal(quantize(halves)[exact], (k + 1)[exact])
    assert np.array_equal(quantize(k / 255.0), k)  # exact levels map to themselves


def test_quantize_float32_is_computed_in_float64():
    assert quantize(np.float32(0.5 / 255)) == 1
    assert quantize(np.full((2, 2, 3), 0.5, dtype=np.float32)).shape == (2, 2, 3)


def test_identical_images():
    image = random_image(1)
    coverage = np.ones(image.shape[:2], dtype=bool)
    error = image_error(image, image.copy(), coverage, coverage)
    assert error == ImageError(mae=0.0, max_abs=0.0, psnr=math.inf, covered_both=600, only_image=0,
                               only_reference=0)


def test_known_offset():
    reference = np.full((10, 10, 3), 100, dtype=np.uint8)
    image = reference.copy()
    image[..., 0] += 3  # R off by 3, G and B exact
    coverage = np.ones((10, 10), dtype=bool)
    error = image_error(image, reference, coverage, coverage)
    assert error.mae == pytest.approx(1.0)   # (3 + 0 + 0) / 3
    assert error.max_abs == 3.0
    assert error.psnr == pytest.approx(10.0 * math.log10(255.0 ** 2 / 3.0))  # MSE = 9 / 3
    # Unsigned arithmetic must not wrap: an image darker than the reference gives the same figures.
    assert image_error(reference, image, coverage, coverage) == error


def test_coverage_mismatch_is_counted_separately():
    reference = np.full((4, 5, 3), 50, dtype=np.uint8)
    image = reference.copy()
    cov = np.zeros((4, 5), dtype=bool)
    ref_cov = np.zeros((4, 5), dtype=bool)
    cov[:, :3] = True        # columns 0..2
    ref_cov[:, 1:] = True    # columns 1..4
    image[:, 0] = 255        # wildly off, but only the image covers it: not in the error
    reference[:, 4] = 0      # likewise for the reference
    error = image_error(image, reference, cov, ref_cov)
    assert (error.covered_both, error.only_image, error.only_reference) == (8, 4, 8)
    assert error.mae == 0.0 and error.psnr == math.inf


def test_background_coloured_pixels_still_count():
    # A covered pixel equal to the background is not "uncovered": coverage is the mask's call.
    reference = np.zeros((2, 2, 3), dtype=np.uint8)
    image = reference.copy()
    image[0, 0] = 10
    covered = np.ones((2, 2), dtype=bool)
    error = image_error(image, reference, covered, covered)
    assert error.covered_both == 4 and error.max_abs == 10.0 and error.mae == pytest.approx(30 / 12)


def test_no_overlap_gives_nan():
    image = random_image(2, (3, 3, 3))
    cov = np.zeros((3, 3), dtype=bool)
    error = image_error(image, image, cov, cov)
    assert math.isnan(error.mae) and math.isnan(error.psnr) and error.covered_both == 0


def test_float_intensities_are_quantised_first():
    intensity = np.full((3, 3, 3), 0.5)      # -> 128
    reference = np.full((3, 3, 3), 127, dtype=np.uint8)
    unclamped = np.full((3, 3, 3), 1.7)      # -> 255
    cov = np.ones((3, 3), dtype=bool)
    assert image_error(intensity, reference, cov, cov).max_abs == 1.0
    assert image_error(unclamped, np.full((3, 3, 3), 255, dtype=np.uint8), cov, cov).mae == 0.0


def test_alpha_channel_is_coverage():
    rgba = np.zeros((2, 3, 4), dtype=np.uint8)
    rgba[..., :3] = 40
    rgba[0, :, 3] = 255
    reference = np.zeros((2, 3, 4), dtype=np.uint8)
    reference[..., :3] = 42
    reference[:, 0, 3] = 255
    error = image_error(rgba, reference)
    assert (error.covered_both, error.only_image, error.only_reference) == (1, 2, 1)
    assert error.mae == 2.0
    with pytest.raises(ValueError):
        image_error(rgba[..., :3], reference)  # no alpha, no mask


def test_shape_mismatch_raises():
    cov = np.ones((3, 3), dtype=bool)
    with pytest.raises(ValueError):
        image_error(random_image(3, (3, 3, 3)), random_image(4, (3, 4, 3)), cov, cov)


def test_highlight_error_uses_only_the_highlight():
    reference = np.full((4, 4, 3), 100, dtype=np.uint8)
    image = reference.copy()
    image[:2] += 20                    # error only in the top half
    cov = np.ones((4, 4), dtype=bool)
    specular = np.zeros((4, 4, 3))
    specular[2:, 2:] = 0.3             # highlight in the bottom-right quarter
    specular[0, 0] = 0.05              # below the threshold
    assert highlight_mask(specular, cov).sum() == 4
    error = highlight_error(image, reference, cov, cov, specular)
    assert error.covered_both == 4 and error.mae == 0.0
    specular[0, 1] = 0.2               # now the highlight touches the wrong pixels
    error = highlight_error(image, reference, cov, cov, specular)
    assert error.covered_both == 5 and error.max_abs == 20.0
    partial = cov.copy()
    partial[3, 3] = False
    assert highlight_error(image, reference, partial, cov, specular).only_reference == 1


def test_mach_band_measure_sees_kinks_not_smooth_errors():
    height, width = 16, 64
    rows, cols = np.mgrid[0:height, 0:width].astype(np.float64)
    reference = np.stack([0.2 + 0.004 * cols + 0.002 * rows] * 3, axis=-1)  # a smooth ramp, in (0, 1)
    cov = np.ones((height, width), dtype=bool)
    assert mach_band_measure(reference, reference, cov, cov) == 0.0
    offset = reference + 10.0 / 255.0                          # large constant error
    linear = reference + (0.3 * cols + 0.1 * rows)[..., None] / 255.0  # large linear error
    assert mach_band_measure(offset, reference, cov, cov) < 1e-9
    assert mach_band_measure(linear, reference, cov, cov) < 1e-9
    # A crease: the error's slope jumps by 2 units per pixel at column 32, as Gouraud's does
    # along an edge. Only the horizontal stencil centred on column 32 sees it, once per row.
    kink = 2.0
    kinked = reference + (np.maximum(cols - 32.0, 0.0) * kink)[..., None] / 255.0
    n_stencils = height * (width - 2) + (height - 2) * width
    expected = 3 * height * kink / (3 * n_stencils)
    assert mach_band_measure(kinked, reference, cov, cov) == pytest.approx(expected, rel=1e-9)
    # Stencils need all three pixels covered in both: uncovered column 32 hides the crease.
    holes = cov.copy()
    holes[:, 32] = False
    assert mach_band_measure(kinked, reference, holes, cov) < 1e-9
    assert math.isnan(mach_band_measure(reference, reference, np.zeros_like(cov), cov))


def test_mach_band_measure_on_8bit_images():
    image = random_image(5)
    cov = np.ones(image.shape[:2], dtype=bool)
    assert mach_band_measure(image, image, cov, cov) == 0.0
    assert mach_band_measure(image, np.zeros_like(image), cov, cov) > 10.0
