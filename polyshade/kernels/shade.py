"""The shade stage: turn the raster stage's buffers into linear RGB intensities.

Phong shading runs here, once per visible pixel (deferred): the edge walker has already written the
interpolated normal and position of the nearest surface into the G-buffer, so hidden fragments are
never lit. Flat and unlit modes only look up a colour per visible triangle, Gouraud copies the
interpolated intensities. One pass writes every pixel of the frame exactly once.
"""
import math

from numba import njit, prange

from .lighting import illuminate

# An interpolated normal shorter than this cannot be normalised reliably (SPEC: fall back to the face normal).
MIN_NORMAL_LENGTH = 1e-6


# How resolve() turns a covered pixel into a colour.
RESOLVE_CONSTANT = 0   # none: the material colour
RESOLVE_TABLE = 1      # flat: one colour per draw triangle
RESOLVE_COPY = 2       # gouraud: the interpolated intensities in the G-buffer
RESOLVE_PHONG = 3      # phong: the illumination model at the interpolated normal and position


@njit(cache=True, parallel=True)
def resolve(how, tri_id, gbuf, colors, draw_face, draw_facing, face_normals, material, lights, background, out):
    """Write every pixel's linear RGB intensity once: background, or the visible surface's colour.

    how: RESOLVE_* code. tri_id: (H, W) int32 draw-list index or -1. gbuf: (H, W, C) float64 channels
    of the visible surface (gouraud: RGB; phong: world-space normal (not unit) then position).
    colors: (T, 3) per draw triangle for RESOLVE_TABLE, (1, 3) the constant for RESOLVE_CONSTANT.
    draw_face: (T,) source face of each draw triangle; draw_facing: (T,) +1 / -1, a visible back
    face is lit with its normal flipped; face_normals: (m, 3) unit world space, the fallback of an
    interpolated normal too short to normalise (SPEC). background: (3,). out: (H, W, 3) float64.
    """
    height, width = tri_id.shape
    for row in prange(height):
        for i in range(width):
            t = tri_id[row, i]
            if t < 0:
                out[row, i, 0] = background[0]
                out[row, i, 1] = background[1]
                out[row, i, 2] = background[2]
            elif how == RESOLVE_PHONG:
                r, g, b = _shade_pixel(gbuf, row, i, t, draw_face, draw_facing, face_normals, material, lights)
                out[row, i, 0] = r
                out[row, i, 1] = g
                out[row, i, 2] = b
            elif how == RESOLVE_COPY:
                out[row, i, 0] = gbuf[row, i, 0]
                out[row, i, 1] = gbuf[row, i, 1]
                out[row, i, 2] = gbuf[row, i, 2]
            else:
                k = t if how == RESOLVE_TABLE else 0
                out[row, i, 0] = colors[k, 0]
                out[row, i, 1] = colors[k, 1]
                out[row, i, 2] = colors[k, 2]


@njit(cache=True)
def _shade_pixel(gbuf, row, i, t, draw_face, draw_facing, face_normals, material, lights):
    """Phong shading of one pixel: renormalised interpolated normal (face normal if too short)."""
    nx = gbuf[row, i, 0]
    ny = gbuf[row, i, 1]
    nz = gbuf[row, i, 2]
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
        nx = -nx
        ny = -ny
        nz = -nz
    return illuminate(gbuf[row, i, 3], gbuf[row, i, 4], gbuf[row, i, 5], nx, ny, nz, material, lights)
