"""Output: quantisation, sRGB, alpha, and writing image files whole or not at all.

SPEC.md: a pixel's value is floor(clamp(I, 0, 1) * 255 + 0.5) in 8-bit RGB (halves round up), no
gamma unless srgb; uncovered pixels take the background; alpha is 255 where covered, 0 elsewhere;
float output keeps I unclamped and unquantised.
"""
import os

import numpy as np

from .errors import OutputError

# Image formats by file extension: PNG is encoded by polyshade.png (why: see there), the others
# through imageio; .npy is written by numpy.
IMAGE_EXTENSIONS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".bmp": "BMP", ".tif": "TIFF", ".tiff": "TIFF"}
FLOAT_EXTENSIONS = {".npy"}
ALPHA_EXTENSIONS = {".png", ".tif", ".tiff", ".npy"}


def srgb_encode(linear):
    """The sRGB transfer function (IEC 61966-2-1) of linear values in [0, 1]."""
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.power(linear, 1.0 / 2.4) - 0.055)


def quantize(intensity):
    """SPEC's output rule: uint8 = floor(clamp(I, 0, 1) * 255 + 0.5) per value (halves round up).

    intensity: any-shape float array of linear intensities, unclamped. Computed in float64 whatever
    the input dtype (a float32 I * 255 can land on the other side of a half). NaN, which SPEC says
    must never reach an image, becomes 0 rather than an undefined integer cast.
    """
    i = np.asarray(intensity, dtype=np.float64)
    i = np.where(np.isnan(i), 0.0, i)
    return np.floor(np.clip(i, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def to_output(intensity, coverage, *, alpha=False, float_output=False, srgb=False):
    """The image a caller gets from the linear intensities (H, W, 3) and coverage (H, W) of a frame.

    uint8 (H, W, 3), or (H, W, 4) with alpha; float_output gives float64 unclamped intensities
    (alpha channel 1.0 / 0.0). srgb applies the sRGB transfer function before quantising.
    """
    if float_output:
        values = srgb_encode(intensity) if srgb else intensity
        if alpha:
            values = np.concatenate([values, coverage[..., None].astype(np.float64)], axis=-1)
        return values
    rgb = quantize(srgb_encode(intensity) if srgb else intensity)
    if alpha:
        a = np.where(coverage, 255, 0).astype(np.uint8)[..., None]
        rgb = np.concatenate([rgb, a], axis=-1)
    return rgb


def output_kind(path):
    """'float' for .npy, 'image' for the image formats (IMAGE_EXTENSIONS); OutputError otherwise."""
    ext = os.path.splitext(str(path))[1].lower()
    if ext in FLOAT_EXTENSIONS:
        return "float"
    if ext in IMAGE_EXTENSIONS:
        return "image"
    known = ", ".join(sorted(set(IMAGE_EXTENSIONS) | FLOAT_EXTENSIONS))
    raise OutputError(f"{path}: unknown output format {ext or '(no extension)'!r}; use one of {known}")


def check_writable(path):
    """Fail early, before rendering, when `path` cannot be written (unknown format, missing folder)."""
    output_kind(path)
    check_folder(path)


def check_folder(path):
    """OutputError unless `path` names a file that can be created: its folder exists and is writable."""
    folder = os.path.dirname(os.path.abspath(str(path)))
    if not os.path.isdir(folder):
        raise OutputError(f"{path}: folder {folder} does not exist")
    if os.path.isdir(str(path)):
        raise OutputError(f"{path}: is a directory")
    if not os.access(folder, os.W_OK):
        raise OutputError(f"{path}: folder {folder} is not writable")


def encode(image, path):
    """The bytes of `image` in the format of `path`'s extension."""
    kind = output_kind(path)
    if kind == "float":
        import io

        buf = io.BytesIO()
        np.save(buf, np.asarray(image))
        return buf.getvalue()
    ext = os.path.splitext(str(path))[1].lower()
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise OutputError(f"{path}: {ext} needs an 8-bit image; write float output as .npy")
    if image.ndim == 3 and image.shape[2] == 4 and ext not in ALPHA_EXTENSIONS:
        raise OutputError(f"{path}: {ext} cannot store an alpha channel; use .png or .tif")
    if ext == ".png":
        from .png import encode_png

        return encode_png(image)
    import imageio.v3 as iio

    # TIFF through Pillow: imageio's fallback (its bundled legacy tifffile, used when the tifffile
    # package is absent) calls ndarray.tostring, which numpy 2 removed, and fails on every image.
    plugin = "pillow" if IMAGE_EXTENSIONS[ext] == "TIFF" else None
    return iio.imwrite("<bytes>", image, extension=ext, plugin=plugin)


def write_image(path, image):
    """Write `image` to `path` atomically (polyshade.atomic): whole or not at all.

    A failure leaves no partial file behind; the error is an OutputError naming the path.
    """
    from .atomic import write_bytes

    write_bytes(str(path), encode(image, path))
