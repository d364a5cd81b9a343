"""The edge walker: scanline rasterization of the draw list with incremental interpolation.

One kernel serves every mode. It is generic over the number of interpolated channels C, in
threes: 0 for depth only (none, flat), 3 for Gouraud's RGB intensities, 6 for Phong's normal and
position (more with vertex colours or the normal output).

How a triangle is walked (the classic iterative method, made exact where exactness matters):

- Vertices are snapped to a grid of 1/SUBPIXEL pixel (8 bits of sub-pixel precision, as OpenGL
  implementations do) and kept as int64. The triangle is sorted by y; its long edge (top to bottom
  vertex) and its two short edges are walked scanline by scanline with an exact integer DDA:
  the first pixel whose centre lies right of the edge is carried as quotient and remainder and
  stepped by whole rows, so edge positions never drift and never depend on how many rows came
  before. Two triangles that share an edge compute the same integers for it.
- Coverage follows the top-left fill rule through half-open intervals: scanline centres y_c in
  [y_top, y_bottom), pixel centres x_c in [x_left(y_c), x_right(y_c)). A sample exactly on a shared
  edge therefore belongs to exactly one of its triangles: no cracks, nothing drawn twice.
- Interpolated quantities (depth z_ndc; for perspective-correct interpolation 1/w and channel/w;
  else the channels themselves) are planes over the snapped screen triangle, in float64. At the
  start of every span the value is evaluated directly from the plane equation (so no error is
  carried from row to row), then stepped by its x-gradient pixel by pixel. After n steps the
  accumulated rounding error is at most about n * 2**-53 * (|q| + n |dq/dx|), about 1e-12 of the
  quantity's range for n = 8192 (tests/test_edgewalk.py measures it).
- Depth test: strict less-than (a sample at equal depth keeps the triangle drawn first), and
  samples beyond the far plane (z_ndc > 1) are not drawn.

Rows are split into bands (one per thread, or more: cache-sized under overdraw and for Phong;
kernels/bands.py runs them); raster_rows draws one band: it walks the draw list in order (or the
band's binned part of it), skips the triangles whose rows (draw_rows) miss the band and draws only
its own rows. The depth buffer never races and the image is bit-identical for any number of
threads or bands.
"""
import numpy as np
from .jit import njit

from .indexing import unsigned
from .quantize import quantize_value

# What a pixel's depth holds until a triangle covers it, in place of the +inf that Frame.depth
# shows (empty_depth_to_inf makes it so). Its eight bytes are all 0x7F, so that filling a row with
# it is a memset, which stores whole cache lines without first reading them: a 4K frame's depth
# buffer (66 MB) filled on two threads in 2.0 instead of 3.8 ms. It is finite and far above any
# stored depth (drawn samples have z_ndc <= 1), so the depth test is unchanged.
EMPTY_DEPTH = 1.3824172084878715e+306   # float.fromhex("0x1.f7f7f7f7f7f7fp+1016")
SUBPIXEL = 256           # fixed-point units per pixel
HALF = SUBPIXEL // 2     # a pixel centre's offset within its pixel, in fixed-point units

# What one walk over the draw list does (see raster_rows' `visibility_pass`).
SWEEP_ALL = 0            # depth test, and the channels of every fragment that passes it
SWEEP_DEPTH = 1          # depth test only: depth and triangle id
SWEEP_CHANNELS = 2       # channels only, where the triangle id says the triangle is visible


def empty_depth_to_inf(depth):
    """Turn a depth buffer's EMPTY_DEPTH (every value above 1) into +inf, in place; returns it."""
    np.copyto(depth, np.inf, where=depth > 1.0)
    return depth


@njit(cache=True)
def ceil_div(n, d):
    """ceil(n / d) for int64 n and d > 0, exactly."""
    return -((-n) // d)


@njit(cache=True)
def snap(coord_px):
    """Screen coordinate in pixels to the fixed-point grid (SUBPIXEL units a pixel), halves up."""
    return np.int64(np.floor(coord_px * SUBPIXEL + 0.5))


@njit(cache=True)
def _edge_start(xa, ya, xb, yb, row):
    """Exact DDA state of edge a -> b (ya < yb, fixed point) at scanline `row`.

    The edge's pixel bound at a scanline is ceil((x_edge(y_c) - HALF) / SUBPIXEL): the first pixel
    whose centre lies on or right of the edge. Writing it as N / D with N, D integers, the state is
    (q, r) with N = q * D - r, 0 <= r < D, and stepping one row adds SUBPIXEL * (xb - xa) to N.
    Returns (q, r, q_step, r_step, D).
    """
    den = yb - ya
    d = SUBPIXEL * den
    dx = xb - xa
    yc = row * SUBPIXEL + HALF
    n = (xa - HALF) * den + (yc - ya) * dx
    # The quotients from a float64 division, then made exact by one integer correction: the
    # float quotient is within far less than 1 of the true one (|q| < 2**20 pixels inside the
    # guard band, relative error a few 2**-53). Against two 64-bit integer divisions an edge, the
    # raster of ico8 at 1080p took 34.8-35.6 instead of 36.6-37.0 ms on one thread.
    q = np.int64(np.ceil(n / d))
    r = q * d - n
    if r < 0:
        q += 1
        r += d
    elif r >= d:
        q -= 1
        r -= d
    step = SUBPIXEL * dx
    q_step = np.int64(np.floor(dx / den))
    r_step = step - q_step * d
    if r_step < 0:
        q_step -= 1
        r_step += d
    elif r_step >= d:
        q_step += 1
        r_step -= d
    return q, r, q_step, r_step, d


@njit(cache=True)
def writes_triangle_ids(direct_rgb, visibility_pass):
    """Whether raster_rows fills tri_id: not for Gouraud straight into the framebuffer in one sweep,
    where nothing reads it (the frame's coverage then comes from depth: EMPTY_DEPTH where nothing
    was drawn). That is 4 of the 15 bytes a pixel it would otherwise write: raster_rows over ico7's
    whole 1080p frame on one thread took 15.5-16.2 ms instead of 16.8-17.1."""
    return not direct_rgb or visibility_pass


# _nrt=False: borrow the arrays without reference counting (an array argument otherwise costs an
# atomic increment and decrement a call; docs/architecture.md).
@njit(cache=True, _nrt=False)
def _corner3(channels, channels_back, extra_channels, extra_channels_back, n_mesh, v, back, first):
    """Channels first, first + 1, first + 2 of corner v (a mesh vertex below n_mesh, else a
    clipper's vertex) on the side `back` says."""
    if v < n_mesh:
        source = channels_back if back else channels
        row = unsigned(v)
    else:
        source = extra_channels_back if back else extra_channels
        row = unsigned(v - n_mesh)
    return source[row, first], source[row, first + 1], source[row, first + 2]


@njit(cache=True)
def _plane(at0, at1, at2, ex1, ey1, ex2, ey2, inv_area):
    """(value at corner 0, d/dx, d/dy) of the plane through three corner values, the corners 1 and
    2 at (ex1, ey1) and (ex2, ey2) from corner 0, inv_area the inverse of twice the area."""
    d1 = at1 - at0
    d2 = at2 - at0
    return at0, (d1 * ey2 - d2 * ey1) * inv_area, (d2 * ex1 - d1 * ex2) * inv_area


# Rows of a part's `own` scratch (raster_rows): the three corners' values, then the plane's value
# at the top vertex, d/dx and d/dy; the two rows left over keep the next part's rows a cache line away.
SCRATCH_ROWS = 8


@njit(cache=True, nogil=True, error_model="numpy")
def raster_rows(row_lo, row_hi, bin_tris, bin_lo, bin_hi, screen, fixed, extra_screen, extra_fixed, channels,
                channels_back, extra_channels, extra_channels_back, draw_tris, draw_facing, draw_rows, perspective,
                visibility_pass, depth, tri_id, gbuf, band_row0, direct_rgb, background, rgb_8bit, own, span_w):
    """Rasterize the draw list into rows [row_lo, row_hi) of the depth buffer, triangle-id buffer and
    channel buffer. Returns (samples covered, samples that passed the depth test, pixels covered: those
    whose depth a triangle first set, the frame's coverage count without a pass over the frame).

    bin_tris[bin_lo:bin_hi]: int32 draw-list indices, in draw order, of the triangles to walk: those
    that reach these rows (kernels/bands.py bins them), or all of them (0, 1, ..., T - 1; the walk
    skips the triangles whose rows miss these). A list even then: choosing between the two inside
    the loop cost the Gouraud raster 5-7% (ico7, 1080p); reading the list costs it 2-5%.

    screen: (k, 4) float64 [x_screen, y_screen, z_ndc, 1/w] of the mesh vertices, fixed: (k, 2) int64
    their snapped screen positions; extra_screen (e, 4), extra_fixed (e, 2): the same for the
    clipper's vertices (draw_tris index k + i means extra vertex i).
    channels / channels_back: (k, C) float64 per-vertex values for front / back facing triangles
    (the same array when the side does not matter); extra_channels(_back): (e, C).
    draw_tris: (T, 3) int32; draw_facing: (T,) int8 (+1 front, -1 back); draw_rows: (T, 2) int32, rows
    [first, end) each triangle stays within (at least its rows; a band skips the triangles outside it
    before fetching their corners).
    perspective: interpolate perspective-correctly (else linearly in screen space).
    visibility_pass: walk the draw list twice, first for depth and triangle id only, then for the
    channels of the visible fragments only, so that each pixel's channels are written once however
    many triangles cover it (what pays under heavy overdraw: the pipeline decides); else once,
    writing the channels of every fragment that passes the depth test. The buffers come out the
    same bits either way.
    depth: (H, W) float64, set to EMPTY_DEPTH and then the depth of the visible surface; tri_id: (H, W)
    int32, set to -1 and then the draw-list index of the visible triangle (each band initialises
    its own rows: no separate pass over the frame), unless writes_triangle_ids() says it is not
    needed (then untouched); gbuf: (H, C, W) float64, C = channels.shape[1], a
    multiple of 3 (what the pipeline interpolates is 3-vectors; any C when direct_rgb, unused), gets
    the interpolated channels of the visible triangle, one row of W values per channel (planar: the
    shade stage reads a run of pixels at unit stride), untouched where tri_id is -1. Row r of the
    frame is depth[r - band_row0], tri_id[r - band_row0] and gbuf[r - band_row0]: they may hold
    just these rows (band_row0 = row_lo), as Phong's bands do (rgb_8bit always holds the frame).
    direct_rgb: the three channels are the finished linear RGB (Gouraud), and go straight into
    rgb_8bit (H, 3W) uint8 (the framebuffer's rows, pixel i's RGB at 3i, 3i + 1, 3i + 2: flat rows,
    so that filling one with the background is a vectorised copy) as SPEC's 8-bit values, the
    background (3,) where no triangle covers
    a pixel; gbuf is then unused. This skips the G-buffer's 24 bytes a pixel written here and read
    back by the shade stage, which for Gouraud only copied them (the same values, the same bits).
    own: (SCRATCH_ROWS, >= max(C, 1)) float64 and span_w (>= W,) float64: working rows, overwritten.

    Each span is walked once for depth (and 1/w), then once per group of three channels over the
    pixels it won: every interpolated quantity then lives in a register, where one loop over all
    channels kept them in memory and reloaded them after every store. Two common cases walk a span
    once, testing depth and storing every channel in the same loop, with their planes set up in
    scalars: Gouraud's three channels into the framebuffer (direct_rgb) and six channels into the
    G-buffer (Phong's normal and position), in one sweep; both write the bits the general loops
    do. A triangle's rows are one loop, written out here rather than in a function called per
    triangle (the call, with its 30 arguments, cost as much as the pixels of a small triangle).
    Counts are kept in locals and returned.
    """
    width = depth.shape[1]
    n_channels = channels.shape[1]
    n_mesh = screen.shape[0]
    use_w = perspective and n_channels > 0
    bg0 = quantize_value(background[0])
    bg1 = quantize_value(background[1])
    bg2 = quantize_value(background[2])
    write_ids = writes_triangle_ids(direct_rgb, visibility_pass)
    # The band's rows start as the background: one loop an array (each a run of vector stores; one
    # loop storing depth, ids and three bytes a pixel was not vectorised), the framebuffer's rows
    # copied from the band's first. Filling 1080 rows: 0.78 against 2.10 ms. Depth, ids and a grey
    # background are one byte repeated, which LLVM turns into a memset (see EMPTY_DEPTH).
    grey = bg0 == bg1 and bg1 == bg2
    for row in range(row_lo, row_hi):
        for i in range(width):
            depth[row - band_row0, i] = EMPTY_DEPTH
        if write_ids:
            for i in range(width):
                tri_id[row - band_row0, i] = -1
        if direct_rgb:
            if grey:
                for j in range(3 * width):
                    rgb_8bit[row, j] = bg0
            elif row == row_lo:
                for i in range(width):
                    rgb_8bit[row, 3 * i] = bg0
                    rgb_8bit[row, 3 * i + 1] = bg1
                    rgb_8bit[row, 3 * i + 2] = bg2
            else:
                for j in range(3 * width):
                    rgb_8bit[row, j] = rgb_8bit[row_lo, j]
    vals = own[0:3]
    q0 = own[3]
    dqdx = own[4]
    dqdy = own[5]
    band_covered = 0
    band_written = 0
    band_pixels = 0
    n_sweeps = 2 if visibility_pass and n_channels else 1
    for k in range(n_sweeps):
        sweep = SWEEP_ALL if n_sweeps == 1 else (SWEEP_DEPTH if k == 0 else SWEEP_CHANNELS)
        # Gouraud into the framebuffer in one sweep: its three planes are set up in scalars (the
        # general set-up below goes through the `own` rows, in loops over a channel count LLVM
        # does not know).
        rgb_sweep = direct_rgb and sweep == SWEEP_ALL
        r_at = r_dx = r_dy = g_at = g_dx = g_dy = b_at = b_dx = b_dy = 0.0
        # Six channels into the G-buffer in one sweep (Phong's normal and position): the same, its
        # second group of three planes in u, v, s.
        six_sweep = not direct_rgb and n_channels == 6 and sweep == SWEEP_ALL
        u_at = u_dx = u_dy = v_at = v_dx = v_dy = s_at = s_dx = s_dy = 0.0
        for k_walk in range(bin_lo, bin_hi):
            t = bin_tris[k_walk]
            entry = unsigned(t)  # t's rows of the draw list, without wrap-around (kernels/indexing.py)
            if draw_rows[entry, 0] >= row_hi or draw_rows[entry, 1] <= row_lo:
                continue
            # The corners sorted by y (a tiny fixed network; ties keep their order), as scalars:
            # small arrays here would live in memory, not in registers. Arrays are indexed here,
            # not handed to a helper: a call with an array argument costs an atomic reference
            # count increment and decrement, which in this loop took 46% of the raster's perf samples.
            v0 = draw_tris[entry, 0]
            v1 = draw_tris[entry, 1]
            v2 = draw_tris[entry, 2]
            x0 = fixed[unsigned(v0), 0] if v0 < n_mesh else extra_fixed[unsigned(v0 - n_mesh), 0]
            y0 = fixed[unsigned(v0), 1] if v0 < n_mesh else extra_fixed[unsigned(v0 - n_mesh), 1]
            x1 = fixed[unsigned(v1), 0] if v1 < n_mesh else extra_fixed[unsigned(v1 - n_mesh), 0]
            y1 = fixed[unsigned(v1), 1] if v1 < n_mesh else extra_fixed[unsigned(v1 - n_mesh), 1]
            x2 = fixed[unsigned(v2), 0] if v2 < n_mesh else extra_fixed[unsigned(v2 - n_mesh), 0]
            y2 = fixed[unsigned(v2), 1] if v2 < n_mesh else extra_fixed[unsigned(v2 - n_mesh), 1]
            if y1 < y0:
                v0, x0, y0, v1, x1, y1 = v1, x1, y1, v0, x0, y0
            if y2 < y1:
                v1, x1, y1, v2, x2, y2 = v2, x2, y2, v1, x1, y1
                if y1 < y0:
                    v0, x0, y0, v1, x1, y1 = v1, x1, y1, v0, x0, y0
            row_top = max(ceil_div(y0 - HALF, SUBPIXEL), row_lo)
            row_bottom = min(ceil_div(y2 - HALF, SUBPIXEL), row_hi)
            if row_top >= row_bottom:
                continue
            area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
            if area2 == 0:
                continue
            # Middle vertex right of the long edge (area2 > 0 in y-down screen space): the long
            # edge is the left one.
            left_is_long = area2 > 0

            # Plane set-up over the snapped triangle, relative to the top vertex, in pixels.
            fx0 = x0 / SUBPIXEL
            fy0 = y0 / SUBPIXEL
            ex1 = (x1 - x0) / SUBPIXEL
            ey1 = (y1 - y0) / SUBPIXEL
            ex2 = (x2 - x0) / SUBPIXEL
            ey2 = (y2 - y0) / SUBPIXEL
            inv_area = SUBPIXEL * SUBPIXEL / area2
            z0 = screen[unsigned(v0), 2] if v0 < n_mesh else extra_screen[unsigned(v0 - n_mesh), 2]
            z1 = screen[unsigned(v1), 2] if v1 < n_mesh else extra_screen[unsigned(v1 - n_mesh), 2]
            z2 = screen[unsigned(v2), 2] if v2 < n_mesh else extra_screen[unsigned(v2 - n_mesh), 2]
            w0 = w1 = w2 = 1.0
            if use_w:
                w0 = screen[unsigned(v0), 3] if v0 < n_mesh else extra_screen[unsigned(v0 - n_mesh), 3]
                w1 = screen[unsigned(v1), 3] if v1 < n_mesh else extra_screen[unsigned(v1 - n_mesh), 3]
                w2 = screen[unsigned(v2), 3] if v2 < n_mesh else extra_screen[unsigned(v2 - n_mesh), 3]
            if rgb_sweep or six_sweep:
                back = draw_facing[entry] < 0
                r0, g0, b0 = _corner3(channels, channels_back, extra_channels, extra_channels_back, n_mesh, v0, back, 0)
                r1, g1, b1 = _corner3(channels, channels_back, extra_channels, extra_channels_back, n_mesh, v1, back, 0)
                r2, g2, b2 = _corner3(channels, channels_back, extra_channels, extra_channels_back, n_mesh, v2, back, 0)
                if six_sweep:
                    u0, v0_, s0 = _corner3(channels, channels_back, extra_channels, extra_channels_back, n_mesh, v0,
                                           back, 3)
                    u1, v1_, s1 = _corner3(channels, channels_back, extra_channels, extra_channels_back, n_mesh, v1,
                                           back, 3)
                    u2, v2_, s2 = _corner3(channels, channels_back, extra_channels, extra_channels_back, n_mesh, v2,
                                           back, 3)
            elif n_channels and sweep != SWEEP_DEPTH:
                back = draw_facing[entry] < 0
                for corner in range(3):
                    v = v0 if corner == 0 else (v1 if corner == 1 else v2)
                    inv_w = w0 if corner == 0 else (w1 if corner == 1 else w2)
                    for ch in range(n_channels):
                        if v < n_mesh:
                            row = unsigned(v)
                            value = channels_back[row, ch] if back else channels[row, ch]
                        else:
                            row = unsigned(v - n_mesh)
                            value = extra_channels_back[row, ch] if back else extra_channels[row, ch]
                        vals[corner, ch] = value * inv_w
            # (value at the top vertex, d/dx, d/dy) of depth, 1/w and each channel (/ w): one _plane
            # for all, so that the RGB sweep's scalars are the general loop's values, bit for bit.
            _, dz_dx, dz_dy = _plane(z0, z1, z2, ex1, ey1, ex2, ey2, inv_area)
            _, dw_dx, dw_dy = _plane(w0, w1, w2, ex1, ey1, ex2, ey2, inv_area)
            if rgb_sweep or six_sweep:
                r_at, r_dx, r_dy = _plane(r0 * w0, r1 * w1, r2 * w2, ex1, ey1, ex2, ey2, inv_area)
                g_at, g_dx, g_dy = _plane(g0 * w0, g1 * w1, g2 * w2, ex1, ey1, ex2, ey2, inv_area)
                b_at, b_dx, b_dy = _plane(b0 * w0, b1 * w1, b2 * w2, ex1, ey1, ex2, ey2, inv_area)
                if six_sweep:
                    u_at, u_dx, u_dy = _plane(u0 * w0, u1 * w1, u2 * w2, ex1, ey1, ex2, ey2, inv_area)
                    v_at, v_dx, v_dy = _plane(v0_ * w0, v1_ * w1, v2_ * w2, ex1, ey1, ex2, ey2, inv_area)
                    s_at, s_dx, s_dy = _plane(s0 * w0, s1 * w1, s2 * w2, ex1, ey1, ex2, ey2, inv_area)
            elif n_channels and sweep != SWEEP_DEPTH:
                for q in range(n_channels):
                    q0[q], dqdx[q], dqdy[q] = _plane(vals[0, q], vals[1, q], vals[2, q], ex1, ey1, ex2, ey2,
                                                     inv_area)

            row_mid = ceil_div(y1 - HALF, SUBPIXEL)
            # Rows [row_top, row_bottom) between the long edge (l*, top to bottom vertex) and a
            # short edge (s*: top to middle vertex above row_mid, middle to bottom below it),
            # in one loop so that the span code exists once.
            lq, lr, lqs, lrs, ld = _edge_start(x0, y0, x2, y2, row_top)
            if row_top < row_mid:
                sq, sr, sqs, srs, sd = _edge_start(x0, y0, x1, y1, row_top)
            else:
                sq, sr, sqs, srs, sd = _edge_start(x1, y1, x2, y2, row_top)
            for row in range(row_top, row_bottom):
                if row == row_mid and row > row_top:
                    # The lower half: the short edge from the middle vertex down.
                    sq, sr, sqs, srs, sd = _edge_start(x1, y1, x2, y2, row)
                if left_is_long:
                    i_left, i_right = lq, sq
                else:
                    i_left, i_right = sq, lq
                i0 = max(i_left, 0)
                i1 = min(i_right, width)
                if i0 < i1:
                    # Direct evaluation at the span start; incremental steps along the span.
                    px = i0 + 0.5 - fx0
                    py = row + 0.5 - fy0
                    z = z0 + dz_dx * px + dz_dy * py
                    iw = w0 + dw_dx * px + dw_dy * py
                    # Every interpolated quantity is a scalar here, so that it stays in a register.
                    passed = 0
                    fresh = 0  # pixels this span covers first (their depth was still EMPTY_DEPTH)
                    if sweep == SWEEP_CHANNELS:
                        # The pixels of the span this triangle won in the depth sweep; their w as it gave them.
                        grow = unsigned(row - band_row0)
                        for i in range(i0, i1):
                            if tri_id[grow, unsigned(i)] == t:
                                span_w[unsigned(i - i0)] = 1.0 / iw
                                passed += 1
                            iw += dw_dx
                    elif rgb_sweep:
                        # Gouraud into the framebuffer: three channels fit in registers beside depth
                        # and 1/w, so one loop tests, interpolates and stores (the same values, stepped
                        # the same way, as the two loops below; 9% less raster time on ico7 at 1080p).
                        band_covered += i1 - i0
                        c0 = r_at + r_dx * px + r_dy * py
                        c1 = g_at + g_dx * px + g_dy * py
                        c2 = b_at + b_dx * px + b_dy * py
                        d0 = r_dx
                        d1 = g_dx
                        d2 = b_dx
                        dz = dz_dx
                        diw = dw_dx
                        # Rows and columns unsigned, in this loop and the others over a span's pixels:
                        # LLVM does not carry i0 >= 0 into the loop, and wraps every access otherwise
                        # (kernels/indexing.py).
                        depth_row = unsigned(row - band_row0)
                        rgb_row = unsigned(row)
                        for i in range(i0, i1):
                            col = unsigned(i)
                            behind = depth[depth_row, col]
                            if z < behind and z <= 1.0:
                                depth[depth_row, col] = z
                                w = 1.0 / iw
                                rgb_8bit[rgb_row, unsigned(3 * i)] = quantize_value(c0 * w)
                                rgb_8bit[rgb_row, unsigned(3 * i + 1)] = quantize_value(c1 * w)
                                rgb_8bit[rgb_row, unsigned(3 * i + 2)] = quantize_value(c2 * w)
                                passed += 1
                                if behind == EMPTY_DEPTH:
                                    fresh += 1
                            z += dz
                            iw += diw
                            c0 += d0
                            c1 += d1
                            c2 += d2
                        band_written += passed
                        band_pixels += fresh
                        passed = 0  # written: the loops over the pixels won have nothing left to do
                    elif six_sweep:
                        # Six channels into the G-buffer: as the RGB sweep, with the triangle id and
                        # channel values in place of 8-bit colours (the same values as the loops
                        # below would store). ico7 Phong at 1080p, one thread: 38.8-40.9 ms a frame
                        # against 42.6-44.2; a first run compiles raster_rows 0.5-0.7 s longer. One
                        # loop for both sweeps, with a branch on the store, compiled 0.5 s less but
                        # cost the Gouraud raster 3-5%.
                        band_covered += i1 - i0
                        c0 = r_at + r_dx * px + r_dy * py
                        c1 = g_at + g_dx * px + g_dy * py
                        c2 = b_at + b_dx * px + b_dy * py
                        c3 = u_at + u_dx * px + u_dy * py
                        c4 = v_at + v_dx * px + v_dy * py
                        c5 = s_at + s_dx * px + s_dy * py
                        d0 = r_dx
                        d1 = g_dx
                        d2 = b_dx
                        d3 = u_dx
                        d4 = v_dx
                        d5 = s_dx
                        dz = dz_dx
                        diw = dw_dx
                        grow = unsigned(row - band_row0)
                        for i in range(i0, i1):
                            col = unsigned(i)
                            behind = depth[grow, col]
                            if z < behind and z <= 1.0:
                                depth[grow, col] = z
                                tri_id[grow, col] = t
                                w = 1.0 / iw
                                gbuf[grow, 0, col] = c0 * w
                                gbuf[grow, 1, col] = c1 * w
                                gbuf[grow, 2, col] = c2 * w
                                gbuf[grow, 3, col] = c3 * w
                                gbuf[grow, 4, col] = c4 * w
                                gbuf[grow, 5, col] = c5 * w
                                passed += 1
                                if behind == EMPTY_DEPTH:
                                    fresh += 1
                            z += dz
                            iw += diw
                            c0 += d0
                            c1 += d1
                            c2 += d2
                            c3 += d3
                            c4 += d4
                            c5 += d5
                        band_written += passed
                        band_pixels += fresh
                        passed = 0
                    else:
                        # Depth test; where it passes, depth, triangle id and (for the channels) w.
                        band_covered += i1 - i0
                        dz = dz_dx
                        diw = dw_dx
                        # (w is 1 exactly without perspective: 1/w is the constant plane 1.)
                        keep_w = n_channels > 0 and sweep == SWEEP_ALL
                        grow = unsigned(row - band_row0)
                        for i in range(i0, i1):
                            col = unsigned(i)
                            behind = depth[grow, col]
                            if z < behind and z <= 1.0:
                                depth[grow, col] = z
                                tri_id[grow, col] = t
                                passed += 1
                                if behind == EMPTY_DEPTH:
                                    fresh += 1
                                if keep_w:
                                    span_w[unsigned(i - i0)] = 1.0 / iw
                            z += dz
                            iw += diw
                        band_written += passed
                        band_pixels += fresh
                    if passed and sweep != SWEEP_DEPTH:
                        # The channels of the pixels won, three at a time: each starts from its plane at the
                        # span's first pixel centre and steps by its x-gradient, as depth did.
                        for first in range(0, n_channels, 3):
                            c0 = q0[first] + dqdx[first] * px + dqdy[first] * py
                            c1 = q0[first + 1] + dqdx[first + 1] * px + dqdy[first + 1] * py
                            c2 = q0[first + 2] + dqdx[first + 2] * px + dqdy[first + 2] * py
                            d0 = dqdx[first]
                            d1 = dqdx[first + 1]
                            d2 = dqdx[first + 2]
                            grow = unsigned(row - band_row0)
                            for i in range(i0, i1):
                                col = unsigned(i)
                                if tri_id[grow, col] == t:
                                    w = span_w[unsigned(i - i0)]
                                    if direct_rgb:
                                        rgb_8bit[unsigned(row), unsigned(3 * i)] = quantize_value(c0 * w)
                                        rgb_8bit[unsigned(row), unsigned(3 * i + 1)] = quantize_value(c1 * w)
                                        rgb_8bit[unsigned(row), unsigned(3 * i + 2)] = quantize_value(c2 * w)
                                    else:
                                        gbuf[grow, first, col] = c0 * w
                                        gbuf[grow, first + 1, col] = c1 * w
                                        gbuf[grow, first + 2, col] = c2 * w
                                c0 += d0
                                c1 += d1
                                c2 += d2
                # Step both edges one row down, exactly.
                lq += lqs
                lr -= lrs
                if lr < 0:
                    lr += ld
                    lq += 1
                sq += sqs
                sr -= srs
                if sr < 0:
                    sr += sd
                    sq += 1
    return band_covered, band_written, band_pixels
