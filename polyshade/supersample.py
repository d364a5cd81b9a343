"""Supersampling anti-aliasing (SSAA) with a box filter, and the frame every output is made from.

`render_filtered(mesh, scene, factor)` renders the scene at `factor` times its width and height (the
same camera: auto-framing depends only on the mesh and the field of view, and the aspect ratio is
unchanged) and averages each block of factor x factor samples into one pixel. The samples of an
output pixel (i, j) are then the centres of a regular factor x factor grid inside it,
((i + (a + 0.5) / factor), (j + (b + 0.5) / factor)) for a, b in 0..factor-1, each weighted equally
(a box filter, the simplest reconstruction; it leaves some aliasing a wider filter would remove).

What is averaged (FilteredFrame):

- ``intensity``: all samples, the background included where a sample is uncovered: the image
  composited over the background, what a render without alpha shows;
- ``coverage_fraction``: the fraction of covered samples, the alpha of an anti-aliased edge;
- ``foreground``: the covered samples only (straight, not premultiplied, colour): what an RGBA
  output stores next to that alpha, so that compositing it over any background gives the same
  edge as rendering over that background;
- ``depth``: the nearest sample's z_ndc (inf where none is covered), ``normal``: the mean of the
  covered samples' normals, renormalised (zeros where none is covered).

With factor 1 every field is the plain render's: coverage_fraction is 0 or 1 and foreground equals
intensity, so one output path serves both.
"""
from dataclasses import dataclass, field

import numpy as np

from .errors import SceneError
from .scene import MAX_IMAGE_SIZE

MAX_FACTOR = 16


@dataclass
class FilteredFrame:
    """A frame after the box filter (shapes for an H x W output).

    intensity (H, W, 3) float64, coverage (H, W) bool (any sample covered), coverage_fraction (H, W)
    float64 in [0, 1], foreground (H, W, 3) float64, depth (H, W) float64 z_ndc (these three None
    when render_filtered was told nothing needs them), normal (H, W, 3) float64 or None (only when
    the "normal" AOV was asked for), camera (resolved), stats (of the supersampled render), factor.
    image (H, W, 3) uint8: the quantised colours, set instead of the float arrays (then None) when
    render_filtered took the 8-bit fast path.
    """

    intensity: np.ndarray
    coverage: np.ndarray
    coverage_fraction: np.ndarray
    foreground: np.ndarray
    depth: np.ndarray
    normal: object
    camera: object
    stats: dict = field(default_factory=dict)
    factor: int = 1
    image: np.ndarray | None = None


def check_factor(factor, scene):
    """SceneError unless 1 <= factor <= 16 and the supersampled image stays within the size limit."""
    if not isinstance(factor, int) or isinstance(factor, bool) or not 1 <= factor <= MAX_FACTOR:
        raise SceneError(f"--ssaa must be an integer from 1 to {MAX_FACTOR}, got {factor!r}")
    if max(scene.width, scene.height) * factor > MAX_IMAGE_SIZE:
        raise SceneError(f"--ssaa {factor} with a {scene.width}x{scene.height} image would render "
                         f"{scene.width * factor}x{scene.height * factor}, beyond the largest side "
                         f"{MAX_IMAGE_SIZE}; use a smaller factor or size")


def _box(values, factor):
    """Mean of each factor x factor block of an (H*f, W*f, ...) array -> (H, W, ...)."""
    h, w = values.shape[0] // factor, values.shape[1] // factor
    return values.reshape(h, factor, w, factor, *values.shape[2:]).mean(axis=(1, 3))


def render_filtered(mesh, scene, factor=1, *, threads=None, aovs=(), quantized=False, alpha=True):
    """Render `mesh` as `scene` describes with factor x factor supersampling; returns a FilteredFrame.

    aovs: any of "depth", "normal", "coverage" (depth and coverage are always there, except as
    below). quantized: the caller only needs 8-bit colours; without supersampling and sRGB the
    frame is then quantised as it is resolved (FilteredFrame.image) and no float image is made.
    alpha: whether the caller needs the coverage (for an alpha channel); on that 8-bit path,
    without alpha and without any AOV (the normal output zeroes its background from the coverage),
    the frame keeps no depth buffer (render_frame's keep_depth) and depth, coverage and
    coverage_fraction are None.
    """
    from .pipeline import render_frame

    check_factor(factor, scene)
    big = scene if factor == 1 else scene.with_overrides(width=scene.width * factor,
                                                         height=scene.height * factor)
    wanted = tuple(a for a in aovs if a == "normal")
    if quantized and factor == 1 and not scene.srgb:
        keep_depth = alpha or bool(aovs)  # every AOV reads depth or coverage (normal: its background)
        frame = render_frame(mesh, big, threads=threads, aovs=wanted, output="uint8", keep_depth=keep_depth)
        cover = frame.coverage
        return FilteredFrame(intensity=None, coverage=cover,
                             coverage_fraction=None if cover is None else cover.astype(np.float64),
                             foreground=None, depth=frame.depth, normal=frame.normal, camera=frame.camera,
                             stats=frame.stats, factor=1, image=frame.image)
    frame = render_frame(mesh, big, threads=threads, aovs=wanted)
    normal = frame.normal
    if factor == 1:
        cover = frame.coverage
        return FilteredFrame(intensity=frame.intensity, coverage=cover, coverage_fraction=cover.astype(np.float64),
                             foreground=frame.intensity, depth=frame.depth, normal=normal, camera=frame.camera,
                             stats=frame.stats, factor=1)
    cover_samples = frame.coverage.astype(np.float64)
    fraction = _box(cover_samples, factor)
    coverage = fraction > 0.0
    intensity = _box(frame.intensity, factor)
    background = np.asarray(scene.background, dtype=np.float64)
    covered_sum = _box(frame.intensity * cover_samples[..., None], factor)
    with np.errstate(invalid="ignore", divide="ignore"):
        foreground = np.where(coverage[..., None], covered_sum / fraction[..., None], background)
    h, w = scene.height, scene.width
    depth = frame.depth.reshape(h, factor, w, factor).min(axis=(1, 3))
    if normal is not None:
        summed = _box(np.asarray(normal, dtype=np.float64), factor)
        length = np.linalg.norm(summed, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            normal = np.where(length > 1e-12, summed / length, 0.0)
    return FilteredFrame(intensity=intensity, coverage=coverage, coverage_fraction=fraction, foreground=foreground,
                         depth=depth, normal=normal, camera=frame.camera, stats=frame.stats, factor=factor)


def to_output(frame, *, alpha=False, float_output=False, srgb=False):
    """The image of a FilteredFrame, as polyshade.image.to_output makes it for a plain frame.

    Without alpha: the composited intensity. With alpha: the foreground colour and alpha =
    coverage_fraction (255 / 0 without supersampling, as SPEC.md says; in between on anti-aliased
    edges), quantised like colours (floor(a * 255 + 0.5)); float output keeps the fraction.
    """
    from .image import quantize, srgb_encode

    if frame.image is not None:  # the 8-bit fast path: colours already quantised, background included
        if float_output:
            raise ValueError("this frame was rendered quantised; render_filtered(quantized=False) for floats")
        if alpha:
            return np.concatenate([frame.image, quantize(frame.coverage_fraction)[..., None]], axis=-1)
        return frame.image
    colour = frame.foreground if alpha else frame.intensity
    if srgb:
        colour = srgb_encode(colour)
    if float_output:
        return np.concatenate([colour, frame.coverage_fraction[..., None]], axis=-1) if alpha else colour
    rgb = quantize(colour)
    if alpha:
        rgb = np.concatenate([rgb, quantize(frame.coverage_fraction)[..., None]], axis=-1)
    return rgb
