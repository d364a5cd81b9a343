"""The shade stage: turn the raster stage's buffers into linear RGB intensities.

Phong shading runs here, once per visible pixel (deferred): the edge walker has already written the
interpolated normal and position of the nearest surface into the G-buffer, so hidden fragments are
never lit (phong_rows, called for each band as soon as kernels/bands.py has drawn it). Flat and
unlit modes only look up a colour per visible triangle, Gouraud copies the interpolated intensities
(resolve). Every pixel of the frame is written exactly once.
"""
import math

import numpy as np
from .indexing import unsigned
from .jit import njit

from ..workers import parts_for, run_parts
from .quantize import quantize_level, quantize_value
from .lighting import (COLUMNS, W_CB, W_CG, W_CR, W_NX, W_NY, W_NZ, W_PX, W_PY, W_PZ, W_R, W_G, W_B, W_ROWS,
                       illuminate_columns)

# An interpolated normal shorter than this cannot be normalised reliably (SPEC: fall back to the face normal).
MIN_NORMAL_LENGTH = 1e-6


# How resolve() turns a covered pixel into a colour.
RESOLVE_CONSTANT = 0   # none: the material colour
RESOLVE_TABLE = 1      # flat: one colour per draw triangle
RESOLVE_COPY = 2       # gouraud: the interpolated intensities in the G-buffer


def resolve(how, tri_id, gbuf, copy_from, colors, colors_8bit, background, quantized, out, out_8bit):
    """Write every pixel's linear RGB intensity once, for every mode but Phong (phong_rows): the
    background, or the visible surface's colour; a band of rows per current thread (polyshade.workers).

    how: RESOLVE_* code. tri_id: (H, W) int32 draw-list index or -1. gbuf: (H, C, W) float64
    channels of the visible surface, one row of W values per channel (planar, so that a run of
    pixels reads each channel at unit stride); copy_from: the first of the three channels holding
    the RGB to copy. colors: (T, 3) per draw triangle for RESOLVE_TABLE; row 0 is the material
    colour otherwise. colors_8bit: (T, 3) uint8, the 8-bit levels of colors (quantize_value) for
    RESOLVE_TABLE into 8 bits, looked up rather than quantised again at every pixel (a 3840x2160
    flat frame's resolve took three times the none frame's); lighting.NO_LEVELS otherwise.
    background: (3,).
    quantized: write SPEC's 8-bit values to out_8bit (H, W, 3) uint8 (the finished framebuffer, no
    float image at all); else linear intensities to out (H, W, 3) float64. The other array is unused.
    """
    run_parts(resolve_band, _n_bands(tri_id), how, tri_id, gbuf, copy_from, colors, colors_8bit, background,
              quantized, out, out_8bit)


# Pixels per band at least (polyshade.workers.parts_for): copying a 512x512 frame (0.8 ms) was no
# faster on two threads than on one; renormalising every pixel's normal (the normal output) costs
# several times as much a pixel.
MIN_PIXELS_PER_BAND = 262144
MIN_LIT_PIXELS_PER_BAND = 32768


def _n_bands(tri_id, lit=False):
    return min(tri_id.shape[0], parts_for(tri_id.size, MIN_LIT_PIXELS_PER_BAND if lit else MIN_PIXELS_PER_BAND))


@njit(cache=True, nogil=True, error_model="numpy")
def resolve_band(band, n_bands, how, tri_id, gbuf, copy_from, colors, colors_8bit, background, quantized, out,
                 out_8bit):
    """resolve() of every mode but Phong, rows [band * H // n_bands, (band + 1) * H // n_bands)
    (polyshade.workers.run_parts runs the bands). Arguments as resolve()'s."""
    height, width = tri_id.shape
    # Rows as views indexed from 0 (no negative-index fix-ups), and the constant colours quantised
    # once a call rather than three values a pixel.
    bg0 = quantize_value(background[0])
    bg1 = quantize_value(background[1])
    bg2 = quantize_value(background[2])
    c0 = c1 = c2 = np.uint8(0)
    if how == RESOLVE_CONSTANT:  # (a table of no drawn triangles has no row 0)
        c0 = quantize_value(colors[0, 0])
        c1 = quantize_value(colors[0, 1])
        c2 = quantize_value(colors[0, 2])
    for row in range(band * height // n_bands, (band + 1) * height // n_bands):
        ids = tri_id[row]
        if quantized:
            pixels = out_8bit[row]
            for i in range(width):
                t = ids[i]
                if t < 0:
                    pixels[i, 0] = bg0
                    pixels[i, 1] = bg1
                    pixels[i, 2] = bg2
                elif how == RESOLVE_COPY:
                    pixels[i, 0] = quantize_value(gbuf[row, copy_from, i])
                    pixels[i, 1] = quantize_value(gbuf[row, copy_from + 1, i])
                    pixels[i, 2] = quantize_value(gbuf[row, copy_from + 2, i])
                elif how == RESOLVE_TABLE:
                    entry = unsigned(t)  # t >= 0 here: no wrap-around (kernels/indexing.py)
                    pixels[i, 0] = colors_8bit[entry, 0]
                    pixels[i, 1] = colors_8bit[entry, 1]
                    pixels[i, 2] = colors_8bit[entry, 2]
                else:
                    pixels[i, 0] = c0
                    pixels[i, 1] = c1
                    pixels[i, 2] = c2
        else:
            values = out[row]
            for i in range(width):
                t = ids[i]
                if t < 0:
                    values[i, 0] = background[0]
                    values[i, 1] = background[1]
                    values[i, 2] = background[2]
                elif how == RESOLVE_COPY:
                    values[i, 0] = gbuf[row, copy_from, i]
                    values[i, 1] = gbuf[row, copy_from + 1, i]
                    values[i, 2] = gbuf[row, copy_from + 2, i]
                else:
                    k = t if how == RESOLVE_TABLE else 0
                    values[i, 0] = colors[k, 0]
                    values[i, 1] = colors[k, 1]
                    values[i, 2] = colors[k, 2]


@njit(cache=True, nogil=True, error_model="numpy")
def phong_rows(row_lo, row_hi, tri_id, gbuf, band_row0, normal_at, position_at, color_at, colors, draw_face,
               draw_facing, face_normals, material, lights, background, quantized, out, out_8bit, want_normal,
               normal_out, own):
    """The Phong shade of rows [row_lo, row_hi): background where tri_id is -1, else illuminate() at
    the interpolated position with surface_normal() and the surface colour, lighting the pixels of
    a row in runs of up to lighting.COLUMNS covered pixels at once (lighting.illuminate_columns:
    SIMD loops, the same bits as illuminate()).

    colors, background, quantized, out, out_8bit: as resolve()'s. tri_id: (rows, W) int32 and gbuf:
    (rows, C, W) float64 planar channels, row r of the frame at tri_id[r - band_row0] and gbuf[r -
    band_row0] (both may hold just these rows); normal_at / position_at / color_at: the first of
    the three channels holding the world-space normal (not unit), the world position and the
    surface colour (-1: not there; then
    the face normal, and the material colour colors[0]). draw_face: (T,) source face of each draw
    triangle; draw_facing: (T,) +1 / -1, a visible back face is lit with its normal flipped;
    face_normals: (m, 3) unit world space, the fallback of an interpolated normal too short to
    normalise (SPEC). material, lights: lighting.pack_lighting's. want_normal: also write the
    normal output, normal_out (H, W, 3) float64 (as surface_normals_band does). own: (W_ROWS *
    COLUMNS,) float64, overwritten.

    The G-buffer's planar rows give every channel of a run at unit stride, so copying it into the
    work rows and normalising the normals are SIMD loops too.
    """
    width = tri_id.shape[1]
    n = COLUMNS
    bg0 = quantize_value(background[0])
    bg1 = quantize_value(background[1])
    bg2 = quantize_value(background[2])
    for row in range(row_lo, row_hi):
        grow = row - band_row0
        row_ids = tri_id[grow]  # a view indexed from 0: the scans below have no negative-index fix-ups
        i = 0
        while i < width:
            # (i counts up from 0, which LLVM cannot see through these loops: unsigned() drops the
            # negative-index fix-up of each read.)
            if row_ids[unsigned(i)] < 0:
                # A run of background pixels, written through views (no negative-index fix-ups) with
                # the background quantised once.
                start = i
                while i < width and row_ids[unsigned(i)] < 0:
                    i += 1
                if quantized:
                    pixels = out_8bit[row, start:i]
                    for j in range(i - start):
                        pixels[j, 0] = bg0
                        pixels[j, 1] = bg1
                        pixels[j, 2] = bg2
                else:
                    values = out[row, start:i]
                    for j in range(i - start):
                        values[j, 0] = background[0]
                        values[j, 1] = background[1]
                        values[j, 2] = background[2]
                if want_normal:
                    normals = normal_out[row, start:i]
                    for j in range(i - start):
                        normals[j, 0] = 0.0
                        normals[j, 1] = 0.0
                        normals[j, 2] = 0.0
                continue
            start = i
            end = min(width, start + n)
            while i < end and row_ids[unsigned(i)] >= 0:
                i += 1
            m = i - start
            # The run's channels as views indexed from 0: with indices LLVM knows are not negative,
            # the copies and the normalisation have no negative-index fix-ups and vectorise.
            ids = row_ids[start:i]
            # surface_normal() of each pixel: the renormalised normal ...
            if normal_at >= 0:
                gx = gbuf[grow, normal_at, start:i]
                gy = gbuf[grow, normal_at + 1, start:i]
                gz = gbuf[grow, normal_at + 2, start:i]
                for j in range(m):
                    nx = gx[j]
                    ny = gy[j]
                    nz = gz[j]
                    length = math.sqrt(nx * nx + ny * ny + nz * nz)
                    own[W_NX * n + j] = nx / length
                    own[W_NY * n + j] = ny / length
                    own[W_NZ * n + j] = nz / length
                    own[W_R * n + j] = length  # (W_R is free until the lighting)
            else:
                for j in range(m):
                    own[W_R * n + j] = 0.0
            # ... the face normal where it is too short, flipped on a back face.
            for j in range(m):
                t = unsigned(ids[j])  # a drawn triangle (the run has no -1): no wrap-around (kernels/indexing.py)
                if own[W_R * n + j] < MIN_NORMAL_LENGTH:
                    f = draw_face[t]
                    own[W_NX * n + j] = face_normals[f, 0]
                    own[W_NY * n + j] = face_normals[f, 1]
                    own[W_NZ * n + j] = face_normals[f, 2]
                if draw_facing[t] < 0:
                    own[W_NX * n + j] = -own[W_NX * n + j]
                    own[W_NY * n + j] = -own[W_NY * n + j]
                    own[W_NZ * n + j] = -own[W_NZ * n + j]
            if want_normal:
                normals = normal_out[row, start:i]
                for j in range(m):
                    normals[j, 0] = own[W_NX * n + j]
                    normals[j, 1] = own[W_NY * n + j]
                    normals[j, 2] = own[W_NZ * n + j]
            px = gbuf[grow, position_at, start:i]
            py = gbuf[grow, position_at + 1, start:i]
            pz = gbuf[grow, position_at + 2, start:i]
            for j in range(m):
                own[W_PX * n + j] = px[j]
                own[W_PY * n + j] = py[j]
                own[W_PZ * n + j] = pz[j]
            if color_at >= 0:
                cr = gbuf[grow, color_at, start:i]
                cg = gbuf[grow, color_at + 1, start:i]
                cb = gbuf[grow, color_at + 2, start:i]
                for j in range(m):
                    own[W_CR * n + j] = cr[j]
                    own[W_CG * n + j] = cg[j]
                    own[W_CB * n + j] = cb[j]
            else:
                for j in range(m):
                    own[W_CR * n + j] = colors[0, 0]
                    own[W_CG * n + j] = colors[0, 1]
                    own[W_CB * n + j] = colors[0, 2]
            illuminate_columns(own, m, material, lights)
            if quantized:
                # The levels in a SIMD loop (quantize_level), then stored as bytes.
                for j in range(m):
                    own[W_R * n + j] = quantize_level(own[W_R * n + j])
                    own[W_G * n + j] = quantize_level(own[W_G * n + j])
                    own[W_B * n + j] = quantize_level(own[W_B * n + j])
                pixels = out_8bit[row, start:i]
                for j in range(m):
                    pixels[j, 0] = np.uint8(own[W_R * n + j])
                    pixels[j, 1] = np.uint8(own[W_G * n + j])
                    pixels[j, 2] = np.uint8(own[W_B * n + j])
            else:
                values = out[row, start:i]
                for j in range(m):
                    values[j, 0] = own[W_R * n + j]
                    values[j, 1] = own[W_G * n + j]
                    values[j, 2] = own[W_B * n + j]


# _nrt=False: borrow the arrays without reference counting, which in a per-pixel call cost two
# atomic operations (docs/architecture.md, 'No array arguments in per-pixel or per-triangle calls').
@njit(cache=True, _nrt=False)
def surface_normal(gbuf, row, i, normal_at, t, draw_face, draw_facing, face_normals):
    """Unit world-space normal of the surface seen at the pixel whose channels are gbuf[row, :, i],
    drawn by draw triangle t.

    The interpolated normal at gbuf[row, normal_at:+3, i], renormalised; the face normal where it is
    too short to normalise or not interpolated (normal_at < 0, flat shading); flipped on a back face.
    """
    length = 0.0
    if normal_at >= 0:
        nx = gbuf[row, normal_at, i]
        ny = gbuf[row, normal_at + 1, i]
        nz = gbuf[row, normal_at + 2, i]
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
    (For Phong, phong_rows writes it as it lights each band.)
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
