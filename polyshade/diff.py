"""Comparing two image files with SPEC.md's error figures (what `polyshade diff` reports).

Coverage comes from an image's alpha channel (alpha > 0) when it has one; an image without alpha
counts every pixel as covered (SPEC.md: coverage is never guessed from the background colour). A
.npy file holds float intensities (H, W, 3|4), the fourth channel being coverage.
"""
import os

import numpy as np

from .errors import ImageFileError

READABLE = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".npy")


def read_image(path):
    """(rgb (H, W, 3) uint8 or float64, coverage (H, W) bool or None) of an image file."""
    path = str(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in READABLE:
        raise ImageFileError(f"{path}: unknown image format {ext or '(no extension)'!r}; "
                             f"use one of {', '.join(READABLE)}")
    if not os.path.exists(path):
        raise ImageFileError(f"{path}: no such file")
    if os.path.isdir(path):
        raise ImageFileError(f"{path}: is a directory, not an image")
    try:
        if ext == ".npy":
            array = np.load(path, allow_pickle=False)
        else:
            import imageio.v3 as iio

            array = iio.imread(path, plugin="pillow")
    except Exception as exc:  # imageio/Pillow/numpy raise many kinds for a broken file
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ImageFileError(f"{path}: cannot be read as an image ({detail})") from None
    array = np.asarray(array)
    if array.ndim == 2:
        array = np.repeat(array[..., None], 3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4):
        raise ImageFileError(f"{path}: expected an RGB or RGBA image, got shape {array.shape}")
    if array.dtype == np.uint16:
        array = (array.astype(np.float64) / 65535.0)
    if array.dtype != np.uint8 and not np.issubdtype(array.dtype, np.floating):
        raise ImageFileError(f"{path}: unsupported pixel type {array.dtype}")
    coverage = None
    if array.shape[2] == 4:
        coverage = array[..., 3] > 0
    return array[..., :3], coverage


def diff_files(path_a, path_b):
    """(ImageError of B against A (A is the reference), a (H, W, 3) uint8 heat map, its scale)."""
    from .heatmap import heat_image
    from .metrics import image_error

    image_a, cov_a = read_image(path_a)
    image_b, cov_b = read_image(path_b)
    if image_a.shape != image_b.shape:
        raise ImageFileError(f"{path_b}: size {image_b.shape[1]}x{image_b.shape[0]} differs from {path_a}'s "
                             f"{image_a.shape[1]}x{image_a.shape[0]}")
    full = np.ones(image_a.shape[:2], dtype=bool)
    cov_a = full if cov_a is None else cov_a
    cov_b = full if cov_b is None else cov_b
    error = image_error(image_b, image_a, cov_b, cov_a)
    scale = max(1.0, error.max_abs) if np.isfinite(error.max_abs) else 1.0
    return error, heat_image(image_b, image_a, cov_b, cov_a, scale), scale
