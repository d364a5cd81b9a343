"""Extra outputs of a render (AOVs, "arbitrary output variables"): depth, normal, coverage.

`render --aov depth,normal,coverage -o out.png` writes, beside the image, ``out.depth.png``,
``out.normal.png`` and ``out.coverage.png``; with ``-o out.npy`` they are ``.npy`` files instead.
Any other image format (.jpg, .bmp, .tif) gives PNG AOVs (lossless, and 16-bit for depth).

==========  =====================================================  ========================================
AOV         PNG                                                    .npy
==========  =====================================================  ========================================
depth       16-bit grey, OpenGL's window depth: value =            (H, W) float64 z_ndc of the visible
            floor((z_ndc + 1) / 2 * 65535 + 0.5), so 0 is the      surface, +inf where uncovered
            near plane and 65535 the far plane; uncovered pixels
            are 65535 too (tell them apart with the coverage AOV).
            z_ndc is not linear in distance: most of the range
            lies near the near plane, as in an OpenGL depth buffer.
normal      8-bit RGB = floor((n * 0.5 + 0.5) * 255 + 0.5) of      (H, W, 3) float64 unit world-space
            the world-space unit normal n of the visible surface   normals, zeros where uncovered
            (facing the camera on two-sided surfaces); uncovered
            pixels are (0, 0, 0)
coverage    8-bit grey mask, 255 covered, 0 not (with --ssaa the   (H, W) float64 fraction of covered
            fraction of covered samples, quantised)                samples (0.0 or 1.0 without --ssaa)
==========  =====================================================  ========================================
"""
import os

import numpy as np

from .errors import SceneError

AOVS = ("depth", "normal", "coverage")


def parse_aovs(text, key="--aov"):
    """'depth,normal' -> ('depth', 'normal'): known names, in the order given, without repeats."""
    names = [part.strip().lower() for part in str(text).split(",") if part.strip()]
    if not names:
        raise SceneError(f"{key} must name at least one of {', '.join(AOVS)}, got {text!r}")
    for name in names:
        if name not in AOVS:
            raise SceneError(f"{key}: unknown output '{name}'; choose from {', '.join(AOVS)}")
    return tuple(dict.fromkeys(names))


def aov_path(output, name):
    """The path of AOV `name` beside `output`: out.png -> out.depth.png, out.npy -> out.depth.npy."""
    stem, ext = os.path.splitext(str(output))
    return f"{stem}.{name}{'.npy' if ext.lower() == '.npy' else '.png'}"


def aov_array(name, frame, float_output):
    """The array AOV `name` of a FilteredFrame (see the table above)."""
    from .image import quantize

    if name == "depth":
        if float_output:
            return np.asarray(frame.depth, dtype=np.float64)
        window = np.clip((np.asarray(frame.depth, dtype=np.float64) + 1.0) / 2.0, 0.0, 1.0)  # inf -> 1
        return np.floor(window * 65535.0 + 0.5).astype(np.uint16)
    if name == "normal":
        normal = np.asarray(frame.normal, dtype=np.float64)
        if float_output:
            return normal
        rgb = quantize(normal * 0.5 + 0.5)
        rgb[~frame.coverage] = 0
        return rgb
    if name == "coverage":
        return frame.coverage_fraction if float_output else quantize(frame.coverage_fraction)
    raise ValueError(f"unknown AOV {name!r}")


def encode_aov(name, frame, path):
    """The bytes of AOV `name` for `path` (.npy or .png)."""
    import io

    float_output = str(path).lower().endswith(".npy")
    array = aov_array(name, frame, float_output)
    if float_output:
        buf = io.BytesIO()
        np.save(buf, array)
        return buf.getvalue()
    from .png import encode_png

    return encode_png(array)
