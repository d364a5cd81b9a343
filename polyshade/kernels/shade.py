"""The shade stage: turn the raster stage's buffers into linear RGB intensities.

Phong shading runs here, once per visible pixel (deferred): the edge walker has already written the
interpolated normal and position of the nearest surface into the G-buffer, so hidden fragments are
never lit. Flat and unlit modes only look up a colour per visible triangle.
"""
import math

from numba import njit, prange

from .lighting import illuminate

# An interpolated normal shorter than this cannot be normalised reliably (SPEC: fall back to the face normal).
MIN_NORMAL_LENGTH = 1e-6


@njit(cache=True, parallel=True)
def shade_phong(tri_id, gbuf, draw_face, draw_facing, face_normals, material, lights, out):
    """Evaluate the illumination model at every covered pixel.

    tri_id: (H, W) int32 draw-list index or -1. gbuf: (H, W, 6) float64 interpolated world-space
    normal (0..2, not unit) and position (3..5). draw_face: (T,) source face of each draw
    triangle; draw_facing: (T,) +1 / -1, a visible back face is lit with its normal flipped.
    face_normals: (m, 3) unit world-space normals. out: (H, W, 3) float64, written where covered.
    """
    height, width = tri_id.shape
    for row in prange(height):
        for i in range(width):
            t = tri_id[row, i]
            if t < 0:
                continue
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
            r, g, b = illuminate(gbuf[row, i, 3], gbuf[row, i, 4], gbuf[row, i, 5], nx, ny, nz, material, lights)
            out[row, i, 0] = r
            out[row, i, 1] = g
            out[row, i, 2] = b


@njit(cache=True, parallel=True)
def gather_colors(tri_id, colors, out):
    """out[p] = colors[tri_id[p]] at every covered pixel p (flat shading: one colour per triangle).

    colors: (T, 3) float64 per draw triangle. out: (H, W, 3) float64, written where covered.
    """
    height, width = tri_id.shape
    for row in prange(height):
        for i in range(width):
            t = tri_id[row, i]
            if t >= 0:
                out[row, i, 0] = colors[t, 0]
                out[row, i, 1] = colors[t, 1]
                out[row, i, 2] = colors[t, 2]
