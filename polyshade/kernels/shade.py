"""The shade stage: turn the raster stage's buffers into linear RGB intensities.

Phong shading runs here, once per visible pixel (deferred): the edge walker has already written the
interpolated normal and position of the nearest surface into the G-buffer, so hidden fragments are
never lit. Flat and unlit modes only look up a colour per visible triangle, Gouraud copies the
interpolated intensities. One pass writes every pixel of the frame exactly once.
"""
import math

import numpy as np
from .jit import njit

from ..workers import parts_for, run_parts
from .lighting import illuminate

# An interpolated normal shorter than this cannot be normalised reliably (SPEC: fall back to the face normal).
MIN_NORMAL_LENGTH = 1e-6


# How resolve() turns a covered pixel into a colour.
RESOLVE_CONSTANT = 0   # none: the material colour
RESOLVE_TABLE = 1      # flat: one colour per draw triangle
RESOLVE_COPY = 2       # gouraud: the interpolated intensities in the G-buffer
RESOLVE_PHONG = 3      # phong: the illumination model at the interpolated normal and position


# _nrt=False: borrow the arrays without reference counting, which in a per-pixel call cost two
# atomic operations (docs/architecture.md, 'No array arguments in per-pixel or per-triangle calls').
@njit(cache=True, _nrt=False)
def _store(quantized, out, out_8bit, row, i, r, g, b):
    """Write one pixel: linear intensities to `out`, or SPEC's 8-bit values to `out_8bit`."""
    if quantized:
        out_8bit[row, i, 0] = quantize_value(r)
        out_8bit[row, i, 1] = quantize_value(g)
        out_8bit[row, i, 2] = quantize_value(b)
    else:
        out[row, i, 0] = r
        out[row, i, 1] = g
        out[row, i, 2] = b


@njit(cache=True)
def quantize_value(value):
    """SPEC's output rule for one value: floor(clamp(I, 0, 1) * 255 + 0.5); NaN gives 0."""
    if not value > 0.0:
        return np.uint8(0)
    if value >= 1.0:
        return np.uint8(255)
    return np.uint8(math.floor(value * 255.0 + 0.5))


def resolve(how, tri_id, gbuf, copy_from, normal_at, position_at, color_at, colors, draw_face, draw_facing,
            face_normals, material, lights, background, quantized, out, out_8bit):
    """resolve_band() over the whole frame, a band of rows per current thread (polyshade.workers)."""
    run_parts(resolve_band, _n_bands(tri_id, how == RESOLVE_PHONG), how, tri_id, gbuf, copy_from, normal_at,
              position_at, color_at, colors, draw_face, draw_facing, face_normals, material, lights, background,
              quantized, out, out_8bit)


# Pixels per band at least (polyshade.workers.parts_for): copying a 512x512 frame (0.8 ms) was no
# faster on two threads than on one; lighting every pixel (Phong) costs ten times as much.
MIN_PIXELS_PER_BAND = 262144
MIN_LIT_PIXELS_PER_BAND = 32768


def _n_bands(tri_id, lit=False):
    return min(tri_id.shape[0], parts_for(tri_id.size, MIN_LIT_PIXELS_PER_BAND if lit else MIN_PIXELS_PER_BAND))


@njit(cache=True, nogil=True, error_model="numpy")
def resolve_band(band, n_bands, how, tri_id, gbuf, copy_from, normal_at, position_at, color_at, colors, draw_face,
                 draw_facing, face_normals, material, lights, background, quantized, out, out_8bit):
    """Write every pixel's linear RGB intensity once: background, or the visible surface's colour.

    Rows [band * H // n_bands, (band + 1) * H // n_bands); polyshade.workers.run_parts runs the bands.

    how: RESOLVE_* code. tri_id: (H, W) int32 draw-list index or -1. gbuf: (H, W, C) float64 channels
    of the visible surface; copy_from / normal_at / position_at / color_at: where the RGB to copy,
    the world-space normal (not unit), the world position and the surface colour sit in a pixel's
    channels (-1: not there; Phong then uses the material colour).
    colors: (T, 3) per draw triangle for RESOLVE_TABLE; row 0 is the material colour otherwise.
    draw_face: (T,) source face of each draw triangle; draw_facing: (T,) +1 / -1, a visible back
    face is lit with its normal flipped; face_normals: (m, 3) unit world space, the fallback of an
    interpolated normal too short to normalise (SPEC). background: (3,).
    quantized: write SPEC's 8-bit values to out_8bit (H, W, 3) uint8 (the finished framebuffer, no
    float image at all); else linear intensities to out (H, W, 3) float64. The other array is unused.
    """
    height, width = tri_id.shape
    for row in range(band * height // n_bands, (band + 1) * height // n_bands):
        for i in range(width):
            t = tri_id[row, i]
            if t < 0:
                _store(quantized, out, out_8bit, row, i, background[0], background[1], background[2])
            elif how == RESOLVE_PHONG:
                nx, ny, nz = surface_normal(gbuf, row, i, normal_at, t, draw_face, draw_facing, face_normals)
                if color_at >= 0:
                    cr, cg, cb = gbuf[row, i, color_at], gbuf[row, i, color_at + 1], gbuf[row, i, color_at + 2]
                else:
                    cr, cg, cb = colors[0, 0], colors[0, 1], colors[0, 2]
                r, g, b = illuminate(gbuf[row, i, position_at], gbuf[row, i, position_at + 1],
                                     gbuf[row, i, position_at + 2], nx, ny, nz, cr, cg, cb, material, lights)
                _store(quantized, out, out_8bit, row, i, r, g, b)
            elif how == RESOLVE_COPY:
                _store(quantized, out, out_8bit, row, i, gbuf[row, i, copy_from], gbuf[row, i, copy_from + 1],
                       gbuf[row, i, copy_from + 2])
            else:
                k = t if how == RESOLVE_TABLE else 0
                _store(quantized, out, out_8bit, row, i, colors[k, 0], colors[k, 1], colors[k, 2])


# _nrt=False: borrow the arrays without reference counting, which in a per-pixel call cost two
# atomic operations (docs/architecture.md, 'No array arguments in per-pixel or per-triangle calls').
@njit(cache=True, _nrt=False)
def surface_normal(gbuf, row, i, normal_at, t, draw_face, draw_facing, face_normals):
    """Unit world-space normal of the surface seen at pixel (i, row), drawn by draw triangle t.

    The interpolated normal at gbuf[row, i, normal_at:+3], renormalised; the face normal where it is
    too short to normalise or not interpolated (normal_at < 0, flat shading); flipped on a back face.
    """
    length = 0.0
    if normal_at >= 0:
        nx = gbuf[row, i, normal_at]
        ny = gbuf[row, i, normal_at + 1]
        nz = gbuf[row, i, normal_at + 2]
        length = math.sqrt(nx * nx + ny * ny + nz * nz)
    if length < MIN_NORMAL_LENGTH:
        f = draw_face[t]
        nx = face_normals[f, 0]
        ny = face_normals[f, 1]
        nz = face_normals[f, 2]
    else:
        nx /= length
        ny /= length
        nz /= length
    if draw_facing[t] < 0:
        return -nx, -ny, -nz
    return nx, ny, nz


def surface_normals(tri_id, gbuf, normal_at, draw_face, draw_facing, face_normals, out):
    """surface_normals_band() over the whole frame, a band of rows per current thread."""
    run_parts(surface_normals_band, _n_bands(tri_id, True), tri_id, gbuf, normal_at, draw_face, draw_facing,
              face_normals, out)


@njit(cache=True, nogil=True, error_model="numpy")
def surface_normals_band(band, n_bands, tri_id, gbuf, normal_at, draw_face, draw_facing, face_normals, out):
    """The normal output: out (H, W, 3) = surface_normal at every covered pixel, zeros elsewhere.

    Rows [band * H // n_bands, (band + 1) * H // n_bands); polyshade.workers.run_parts runs the bands.
    """
    height, width = tri_id.shape
    for row in range(band * height // n_bands, (band + 1) * height // n_bands):
        for i in range(width):
            t = tri_id[row, i]
            if t < 0:
                out[row, i, 0] = 0.0
                out[row, i, 1] = 0.0
                out[row, i, 2] = 0.0
            else:
                nx, ny, nz = surface_normal(gbuf, row, i, normal_at, t, draw_face, draw_facing, face_normals)
                out[row, i, 0] = nx
                out[row, i, 1] = ny
                out[row, i, 2] = nz
