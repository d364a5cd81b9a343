"""SPEC.md's error figures for comparing a render with a reference.

All figures are in 8-bit units (0..255) over the R, G and B values of the pixels covered in both
images; pixels covered in only one image are counted separately, never mixed into the error.
Coverage comes from a mask (or an RGBA image's alpha), never from comparing colours with the
background: a lit pixel can equal the background.
"""
import dataclasses
import math

import numpy as np

from .image import quantize


@dataclasses.dataclass(frozen=True)
class ImageError:
    """Error figures of an image against a reference (SPEC.md "Error figures").

    mae, max_abs: mean and max of |image - reference| over the R, G, B values of the pixels covered
    in both, 8-bit units (max_abs is integer-valued); psnr: 10 log10(255^2 / MSE) in dB, inf when
    identical. All three are NaN when no pixel is covered in both (so `mae <= tol` fails).
    covered_both, only_image, only_reference: pixel counts.
    """
    mae: float
    max_abs: float
    psnr: float
    covered_both: int
    only_image: int
    only_reference: int

    def summary(self):
        """One line for logs and benchmark tables."""
        return (f"MAE {self.mae:.3f}  max {self.max_abs:.0f}  PSNR {self.psnr:.2f} dB  "
                f"covered {self.covered_both}  only image {self.only_image}  "
                f"only reference {self.only_reference}")


def _rgb(image, what):
    """(rgb (H, W, 3) view, is_uint8) of an (H, W, 3|4) uint8 or float image; ValueError otherwise."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ValueError(f"{what} must be (H, W, 3) or (H, W, 4), got shape {image.shape}")
    if image.dtype != np.uint8 and not np.issubdtype(image.dtype, np.floating):
        raise ValueError(f"{what} must be uint8 or float, got {image.dtype}")
    return image[..., :3], image.dtype == np.uint8


def _as_uint8_rgb(image, what):
    """(H, W, 3) uint8 RGB in 8-bit units from uint8 RGB/RGBA or float intensities (quantised)."""
    rgb, is_uint8 = _rgb(image, what)
    return rgb if is_uint8 else quantize(rgb)


def _as_8bit_rgb(image, what):
    """(H, W, 3) int32 RGB in 8-bit units from uint8 RGB/RGBA or float intensities (quantised)."""
    return _as_uint8_rgb(image, what).astype(np.int32)


def _as_8bit_float(image, what):
    """(H, W, 3) float64 RGB in 8-bit units: uint8 as is, float intensities clamped and scaled, unrounded."""
    rgb, is_uint8 = _rgb(image, what)
    if is_uint8:
        return rgb.astype(np.float64)
    return np.clip(rgb.astype(np.float64), 0.0, 1.0) * 255.0


def _coverage(coverage, image, what):
    """(H, W) bool coverage: the given mask, or an RGBA uint8 image's alpha (> 0) when mask is None."""
    if coverage is None:
        image = np.asarray(image)
        if image.ndim == 3 and image.shape[2] == 4 and image.dtype == np.uint8:
            return image[..., 3] > 0
        raise ValueError(f"{what}: no coverage given and the image has no 8-bit alpha channel")
    return np.asarray(coverage, dtype=bool)


def image_error(image, reference, coverage=None, reference_coverage=None, mask=None):
    """ImageError of `image` against `reference`, both (H, W, 3|4) uint8 or float intensities.

    coverage, reference_coverage: (H, W) bool masks (None: take the image's alpha channel).
    mask: optional (H, W) bool restricting every figure, counts included, to those pixels
    (`highlight_error` uses it).
    """
    img = _as_uint8_rgb(image, "image")
    ref = _as_uint8_rgb(reference, "reference")
    if img.shape != ref.shape:
        raise ValueError(f"image {img.shape[:2]} and reference {ref.shape[:2]} differ in size")
    cov = _coverage(coverage, image, "image")
    ref_cov = _coverage(reference_coverage, reference, "reference")
    if cov.shape != img.shape[:2] or ref_cov.shape != img.shape[:2]:
        raise ValueError(f"coverage masks {cov.shape}, {ref_cov.shape} do not match the image {img.shape[:2]}")
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        cov, ref_cov = cov & mask, ref_cov & mask
    both = cov & ref_cov
    n_both = int(both.sum())
    if n_both == 0:
        mae = max_abs = psnr = math.nan
    else:
        # Differences of 8-bit values fit int16, their squares int32: no float copy of the frame.
        diff = np.abs(img[both].astype(np.int16) - ref[both])  # (n_both, 3)
        mae = float(diff.mean(dtype=np.float64))
        max_abs = float(diff.max())
        mse = float(np.square(diff, dtype=np.int32).mean(dtype=np.float64))
        psnr = math.inf if mse == 0.0 else 10.0 * math.log10(255.0 * 255.0 / mse)
    return ImageError(mae=mae, max_abs=max_abs, psnr=psnr, covered_both=n_both,
                      only_image=int((cov & ~ref_cov).sum()), only_reference=int((ref_cov & ~cov).sum()))


def highlight_mask(specular_intensity, reference_coverage, threshold=0.1):
    """(H, W) bool: the reference's specular highlights.

    specular_intensity: (H, W, 3) float, the reference's specular term alone -- a ray-cast with
    `polyshade.reference.specular_only_material(material)` (ka = kd = 0). A pixel is in the
    highlight where it is covered and its largest channel of specular light is >= threshold
    (default 0.1, about 25 8-bit units: where the highlight is clearly visible, so that the figure
    measures the highlight's shape and not the diffuse shading around it).
    """
    spec = np.asarray(specular_intensity, dtype=np.float64)
    return np.asarray(reference_coverage, dtype=bool) & (spec.max(axis=-1) >= threshold)


def highlight_error(image, reference, coverage, reference_coverage, specular_intensity, threshold=0.1):
    """ImageError restricted to the reference's specular highlights (`highlight_mask`).

    Gouraud shading's classic failure is here (highlights missed or smeared between vertices), and a
    whole-image MAE dilutes it among the many diffuse pixels. Because the mask lies inside the
    reference's coverage, only_image is always 0; only_reference counts highlight pixels the image
    does not cover.
    """
    mask = highlight_mask(specular_intensity, reference_coverage, threshold)
    return image_error(image, reference, coverage, reference_coverage, mask=mask)


def mach_band_measure(image, reference, coverage, reference_coverage):
    """Mean |second difference| of (image - reference), 8-bit units: kinks the reference lacks.

    Mach bands are seen where the intensity's gradient jumps (Gouraud's piecewise-linear shading
    has a gradient discontinuity along every edge), not where the intensity itself is a little off.
    The discrete second difference e[x-1] - 2 e[x] + e[x+1] of the error e = image - reference
    vanishes for a constant or linear (in x) error and is large at a kink, so this figure ignores
    smooth, even large, errors and picks up creases. It is taken along rows and along columns, per
    R, G, B value, wherever the three pixels of the stencil are covered in both images; the result
    is the mean of their absolute values (0.0 when identical, NaN when no stencil fits).
    Float intensities are used unquantised (clamped to [0, 1], times 255): quantisation noise of
    +-0.5 per value would otherwise add up to ~1 to the figure and drown faint bands. With uint8
    images, compare figures between shading modes of the same scene rather than against an absolute
    threshold. This is a sketch of the idea, a number to compare modes by, not a perceptual model.
    """
    img = _as_8bit_float(image, "image")
    ref = _as_8bit_float(reference, "reference")
    if img.shape != ref.shape:
        raise ValueError(f"image {img.shape[:2]} and reference {ref.shape[:2]} differ in size")
    both = np.asarray(coverage, dtype=bool) & np.asarray(reference_coverage, dtype=bool)
    err = img - ref
    values = []
    for axis in (0, 1):  # along columns, then along rows
        e = np.moveaxis(err, axis, 0)
        b = np.moveaxis(both, axis, 0)
        second = e[:-2] - 2.0 * e[1:-1] + e[2:]
        ok = b[:-2] & b[1:-1] & b[2:]
        values.append(np.abs(second[ok]).ravel())
    values = np.concatenate(values)
    return float(values.mean()) if values.size else math.nan
