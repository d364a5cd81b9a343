"""The raster stage in bands of rows, on the current threads; for Phong, each band lit as soon as it
is drawn, while its G-buffer is in the cache (and, for an image whose depth is not kept, Gouraud
into 8 bits, none and flat in the same bands, each with a depth buffer of its part's: draw_direct,
draw_resolved).

A band is drawn by one part (a thread's run, polyshade.workers), which draws bands in turn until
none is left: each part takes the next band not yet taken (top to bottom), calling the edge walker
(edgewalk.raster_rows) and, for Phong, the shade kernel (shade.phong_rows) once a band. A part
that finishes its bands early, because its rows held fewer pixels or its thread was held up by
another process, takes more of them, rather than waiting for the other parts. Every band walks
the triangles that reach its rows in draw order and writes only its own rows, so the depth buffer
never races and the image is the same bits for any number of bands, parts or threads, whichever
part drew which band.

Why Phong frames are drawn band by band: a 1080p Phong G-buffer is 100 MB (six float64 channels a
pixel). Written by the raster stage for the whole frame and read back by the shade stage, it goes
through main memory: on ico7, one thread, reading it back took 5-7 ms, and the planar layout the
SIMD shade wants (shade.phong_rows) cost the raster stage 4-5 ms more than the interleaved one did,
when written to memory (both measured with the buffer out of the cache). Drawn and lit a band at
a time, a band's G-buffer rows are written and read back in the cache, and one band-sized buffer
per part serves the whole frame. The bands are then thin (BAND_BYTES of buffers each: 60 of them at 1080p),
and walking the whole draw list once per band would cost more than the pixels, so the draw list
is first binned: each band gets the list of the triangles that reach its rows (a counting sort,
which keeps the draw order within a band).
"""
import numpy as np
from .jit import njit

from .. import scratch
from ..workers import PartQueue, current_threads, parts_for, run_parts
from .edgewalk import SCRATCH_ROWS, raster_rows
from .indexing import unsigned
from .lighting import COLUMNS, W_ROWS
from .shade import phong_rows, resolve_band

# Bytes of a Phong band's depth, triangle-id and G-buffer rows (8 + 4 + 8 * channels a pixel) at
# most, about one core's level-2 cache here. ico7 Phong at 1080p, one thread, min of 12 frames:
# 48.1-52.0 ms a frame with these bands (18 rows), against 53.6 / 50.4 / 59.2 ms with bands of
# 0.5 / 1 / 4 MB (the same order in an earlier sweep): thinner bands set up the triangles that
# cross their edges more often, thicker ones no longer keep the G-buffer in the cache.
BAND_BYTES = 2 * 1024 * 1024


def rows_per_band(width, n_channels):
    """Rows of a band of BAND_BYTES (at least 1) of depth, triangle ids and n_channels G-buffer rows."""
    return max(1, BAND_BYTES // (width * (12 + 8 * n_channels)))


def bin_triangles(draw_rows, height, n_bands, bounds=None):
    """Bin the draw list by band: (bin_start (n_bands + 1,) int64, bin_tris int32) such that
    bin_tris[bin_start[b]:bin_start[b + 1]] are the draw-list indices of the triangles whose rows
    [draw_rows[t, 0], draw_rows[t, 1]) reach band b, in draw order (scratch arrays: valid until
    the next frame). Band b is rows [bounds[b], bounds[b + 1]) (bounds: (n_bands + 1,) int64,
    non-decreasing from 0 to height; default uniform_bounds).

    A counting sort in parallel (bin_triangles_part): each part counts its slice of the draw list
    per band, the counts give every (part, band) its place, and each part then writes its
    triangles there, so the bins are the same for any number of parts. ico8 Phong at 1080p (400,000
    drawn faces, 60 bands), in frames, medians of 16 alternated rounds: 3.2 ms on one thread, 2.1 ms
    on two (bin_triangles_part's loops before: 4.6 / 2.9 ms).
    """
    n_tris = draw_rows.shape[0]
    n_parts = parts_for(n_tris, MIN_TRIANGLES_PER_BIN_PART)
    bounds = uniform_bounds(height, n_bands) if bounds is None else bounds
    row_band = scratch.take("row_band", height, np.int32)
    row_band[:] = np.repeat(np.arange(n_bands, dtype=np.int32), np.diff(bounds))
    counts = scratch.take("bin_counts", (n_parts, n_bands), np.int64)
    steps = scratch.take("bin_steps", (n_parts, COUNT_LANES, n_bands + 1), np.int64)
    run_parts(bin_triangles_part, n_parts, draw_rows, row_band, counts, _NO_FACES, steps)
    bin_start = scratch.take("bin_start", n_bands + 1, np.int64)
    bin_start[0] = 0
    np.cumsum(counts.sum(axis=0), out=bin_start[1:])
    # Part p's triangles of band b go after band b's start and the earlier parts' triangles.
    cursors = scratch.take("bin_cursors", (n_parts, n_bands), np.int64)
    cursors[:] = bin_start[:-1] + np.cumsum(counts, axis=0) - counts
    bin_tris = scratch.take("bin_tris", bin_start[n_bands], np.int32)
    run_parts(bin_triangles_part, n_parts, draw_rows, row_band, cursors, bin_tris, steps)
    return bin_start, bin_tris


MIN_TRIANGLES_PER_BIN_PART = 32768
# The count pass keeps this many histograms, triangle t adding to histogram t % COUNT_LANES: the
# draw list's neighbours mostly reach the same band, and one histogram made every count wait for
# the one before it to be stored.
COUNT_LANES = 4


def uniform_bounds(height, n_bands):
    """(n_bands + 1,) int64 row bounds of n_bands bands of (nearly) equal height."""
    return np.arange(n_bands + 1, dtype=np.int64) * height // n_bands


def work_balanced_bounds(row_work, rows_per_bin, height, n_bands):
    """(n_bands + 1,) int64 row bounds of n_bands bands of about equal raster work.

    row_work: (bins,) float64, the work of each bin of rows (bin k is rows [k * rows_per_bin,
    (k + 1) * rows_per_bin) of the `height`; clip.classify_triangles' chunk_row_work summed over
    chunks), taken as spread evenly over its rows. Uniform bounds when there is no work. With a band
    a thread, a mesh that covers more rows in one half of the image keeps every thread busy: the
    Stanford bunny at 1080p has 2.2 times the pixels in its lower half.
    """
    total = float(row_work.sum())
    if not total > 0.0 or n_bands <= 1:
        return uniform_bounds(height, n_bands)
    bins = row_work.shape[0]
    edges = np.minimum(np.arange(bins + 1, dtype=np.int64) * rows_per_bin, height)
    cumulative = np.concatenate(([0.0], np.cumsum(row_work)))
    bounds = np.empty(n_bands + 1, np.int64)
    bounds[0], bounds[n_bands] = 0, height
    for b in range(1, n_bands):
        target = total * b / n_bands
        # The bin k with cumulative[k] < target <= cumulative[k + 1].
        k = min(max(int(np.searchsorted(cumulative, target, side="left")) - 1, 0), bins - 1)
        fraction = (target - cumulative[k]) / row_work[k] if row_work[k] > 0.0 else 0.0
        bounds[b] = int(round(edges[k] + fraction * (edges[k + 1] - edges[k])))
    return np.maximum.accumulate(np.clip(bounds, 0, height))


@njit(cache=True, nogil=True, error_model="numpy")
def bin_triangles_part(part, n_parts, draw_rows, row_band, per_band, bin_tris, steps):
    """bin_triangles' pass over draw-list triangles [part * T // n_parts, (part + 1) * T // n_parts).

    One kernel for both passes (one to compile): with bin_tris of length 0, per_band[part] gets how
    many of them reach each band; else per_band[part, b] is the cursor where the next of them in
    band b goes (advanced past them). row_band: (height,) int32, each row's band (a lookup: two
    divisions a triangle made a pass over ico8's 400,000 drawn faces 3 ms). steps: (n_parts,
    COUNT_LANES, n_bands + 1) int64, the count pass's working rows.

    The count adds 1 at a triangle's first band and -1 past its last, in one of COUNT_LANES
    histograms, and sums them up once: no loop over its bands and no chain of dependent stores
    (ico6 at 3840x2160, 27,206 faces in 48 bands: 153 -> 67 us). The placing pass keeps the cursor
    of the band the last triangle ended in in a register, where the next one mostly goes too
    (210 -> 175 us).
    """
    counting = bin_tris.shape[0] == 0
    n_tris = draw_rows.shape[0]
    first = part * n_tris // n_parts
    rows = draw_rows[first:(part + 1) * n_tris // n_parts]  # indexed from 0: no negative-index fix-ups
    slots = per_band[part]
    if counting:
        lanes = steps[part]
        for lane in range(COUNT_LANES):
            for b in range(lanes.shape[1]):
                lanes[lane, b] = 0
        for t in range(rows.shape[0]):
            row_first, row_end = rows[t, 0], rows[t, 1]
            if row_first < row_end:
                # Unsigned indices: no wrap-around (kernels/indexing.py).
                lane = unsigned(t % COUNT_LANES)
                lanes[lane, unsigned(row_band[unsigned(row_first)])] += 1
                lanes[lane, unsigned(row_band[unsigned(row_end - 1)] + 1)] -= 1
        running = 0
        for b in range(slots.shape[0]):
            for lane in range(COUNT_LANES):
                running += lanes[lane, b]
            slots[b] = running
        return
    held_band = -1  # the band whose cursor is `held` (slots[held_band] is stale meanwhile)
    held = 0
    for t in range(rows.shape[0]):
        row_first, row_end = rows[t, 0], rows[t, 1]
        if row_first < row_end:
            band_first = row_band[unsigned(row_first)]
            band_last = row_band[unsigned(row_end - 1)]
            if band_first == band_last and band_first == held_band:
                bin_tris[unsigned(held)] = first + t
                held += 1
                continue
            if held_band >= 0:
                slots[unsigned(held_band)] = held
            for b in range(band_first, band_last + 1):
                band = unsigned(b)
                bin_tris[unsigned(slots[band])] = first + t
                slots[band] += 1
            held_band = band_last
            held = slots[unsigned(band_last)]
    if held_band >= 0:
        slots[unsigned(held_band)] = held


def rasterize(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels, extra_channels_back,
              draw_tris, draw_facing, draw_rows, perspective, visibility_pass, n_bands, depth, tri_id, gbuf, counters,
              rgb_8bit=None, background=None, n_parts=None, band_rows=None):
    """The raster stage into a G-buffer of the whole frame: edgewalk.raster_rows for each of n_bands
    bands, in n_parts parts (default: one per current thread, at most n_bands).

    Arguments as edgewalk.raster_rows'; gbuf: (H, C, W) float64; counters: (n_bands, 3) int64,
    each band's counts (raster_rows' three). rgb_8bit: None, or the (H, W, 3) uint8 framebuffer (C-contiguous)
    to write the three channels to directly (raster_rows' direct_rgb), with background (3,) for the pixels no
    triangle covers; tri_id is then filled only if edgewalk.writes_triangle_ids() says so.
    band_rows: None (bands of equal height), or (n_bands + 1,) int64 row bounds (work_balanced_bounds).
    """
    direct = rgb_8bit is not None
    if direct and not rgb_8bit.flags.c_contiguous:
        raise ValueError("rasterize: rgb_8bit must be C-contiguous (the edge walker writes its rows flat)")
    _draw(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels, extra_channels_back,
          draw_tris, None, draw_facing, draw_rows, perspective, visibility_pass, n_bands, n_parts, *depth.shape,
          depth, tri_id[None], counters, gbuf[None], False, direct, rgb_8bit if direct else _NO_FRAMEBUFFER,
          background if direct else _NO_BACKGROUND, None, band_rows, None)


def draw_phong(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels, extra_channels_back,
               draw_tris, draw_face, draw_facing, draw_rows, perspective, visibility_pass, n_bands, n_parts, depth,
               counters, normal_at, position_at, color_at, colors, face_normals, material, lights,
               background, quantized, out, out_8bit, normal_out):
    """The raster and shade stages of a Phong frame: each of n_bands bands (see rows_per_band) is
    drawn (edgewalk.raster_rows) into its part's band G-buffer and triangle ids and then lit from
    them (shade.phong_rows), in n_parts parts on the current threads.

    Arguments as rasterize's and shade.phong_rows'; normal_out: None, or (H, W, 3) float64 to get the
    normal output (shade.surface_normals). depth: the frame's (H, W) depth buffer, or None to keep
    depth only a band at a time, like the ids. The triangle ids are a band's too, in the cache
    with its G-buffer: nothing reads them after the band is lit, and a whole frame's (8 MB at 1080p, filled with -1 and written back to memory) cost ico7 Phong at
    1080p, two threads, 0.6-1.9 ms of raster time (16.7-20.7 against 16.1-18.8 ms, 4 alternated
    rounds).
    """
    height, width = (out_8bit if quantized else out).shape[:2]
    band_rows = -(-height // n_bands)
    n_buffers = min(n_parts, n_bands)
    gbufs = scratch.take("band_gbufs", (n_buffers, band_rows, channels.shape[1], width))
    tri_ids = scratch.take("band_tri_ids", (n_buffers, band_rows, width), np.int32)
    depths = depth if depth is not None else scratch.take("band_depths", (n_buffers, band_rows, width))
    lighting = (normal_at, position_at, color_at, colors, face_normals, material, lights, quantized, out, normal_out)
    _draw(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels, extra_channels_back,
          draw_tris, draw_face, draw_facing, draw_rows, perspective, visibility_pass, n_bands, n_parts, height, width,
          depths, tri_ids, counters, gbufs, True, False, out_8bit, background, lighting, None, None)


def draw_resolved(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels,
                  extra_channels_back, draw_tris, draw_facing, draw_rows, perspective, n_bands, n_parts, counters, how,
                  colors, colors_8bit, background, quantized, out, out_8bit):
    """The raster and shade stages of a frame without channels (none, flat) whose depth is not kept:
    each of n_bands bands (rows_per_band) is drawn (edgewalk.raster_rows) into a depth buffer and
    triangle ids of its part's, in the cache, and resolved from them right away (shade.resolve_band
    on the band's rows), in n_parts parts on the current threads. how, colors, colors_8bit,
    background, quantized, out, out_8bit: as shade.resolve()'s; the channels have none (C = 0).
    Other arguments as rasterize's.
    """
    height, width = (out_8bit if quantized else out).shape[:2]
    band_rows = -(-height // n_bands)
    n_buffers = min(n_parts, n_bands)
    tri_ids = scratch.take("band_tri_ids", (n_buffers, band_rows, width), np.int32)
    depths = scratch.take("band_depths", (n_buffers, band_rows, width))
    gbufs = scratch.take("band_gbufs", (n_buffers, band_rows, 0, width))
    _draw(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels, extra_channels_back,
          draw_tris, None, draw_facing, draw_rows, perspective, False, n_bands, n_parts, height, width, depths,
          tri_ids, counters, gbufs, True, False, out_8bit, background, None, None,
          (how, colors, colors_8bit, quantized, out))


def draw_direct(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels,
                extra_channels_back, draw_tris, draw_facing, draw_rows, perspective, visibility_pass, n_bands, n_parts,
                counters, rgb_8bit, background):
    """Gouraud straight into the (H, W, 3) uint8 framebuffer rgb_8bit (rasterize's direct path) in
    n_bands bands of rows (see rows_per_band), each drawn with a depth buffer and triangle ids of its
    part's, in the cache (the frame's depth is not kept). Arguments as rasterize's.
    """
    if not rgb_8bit.flags.c_contiguous:
        raise ValueError("draw_direct: rgb_8bit must be C-contiguous (the edge walker writes its rows flat)")
    height, width = rgb_8bit.shape[:2]
    band_rows = -(-height // n_bands)
    n_buffers = min(n_parts, n_bands)
    tri_ids = scratch.take("band_tri_ids", (n_buffers, band_rows if visibility_pass else 0, width), np.int32)
    depths = scratch.take("band_depths", (n_buffers, band_rows, width))
    gbufs = scratch.take("band_gbufs", (n_buffers, 0, 0, width))  # the direct path has none
    _draw(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels, extra_channels_back,
          draw_tris, None, draw_facing, draw_rows, perspective, visibility_pass, n_bands, n_parts, height, width,
          depths, tri_ids, counters, gbufs, True, True, rgb_8bit, background, None, None, None)


def _draw(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels, extra_channels_back,
          draw_tris, draw_face, draw_facing, draw_rows, perspective, visibility_pass, n_bands, n_parts, height, width,
          depths, tri_ids, counters, gbufs, banded, direct, image, background, lighting, band_rows, resolving):
    framebuffer_rows = image.reshape(height, 3 * width) if direct else _NO_FRAMEBUFFER_ROWS  # a view
    n_parts = min(n_bands, current_threads() if n_parts is None else n_parts)
    band_rows = uniform_bounds(height, n_bands) if band_rows is None else band_rows
    if n_bands > n_parts:
        bin_start, bin_tris = bin_triangles(draw_rows, height, n_bands, band_rows)
        bin_lo, bin_hi = bin_start[:-1], bin_start[1:]
    else:  # one band a part: each walks the whole draw list
        bin_tris = scratch.take_range("every_triangle", draw_tris.shape[0])
        bin_lo, bin_hi = np.zeros(n_bands, np.int64), np.full(n_bands, draw_tris.shape[0], np.int64)
    # Scratch rows, allocated here rather than by np.empty in the kernel: a kernel that calls
    # np.empty carries a reference to numba.np.arrayobj's environment in its cache entry, and
    # loading the entry then imports that module and its dependencies (36 ms of a warm 0.6 s
    # process). Rows are padded to whole 64-byte lines so that two parts never share one.
    n_channels = channels.shape[1]
    channel_scratch = scratch.take("channel_rows", (n_parts, SCRATCH_ROWS, -(-max(n_channels, 1) // 8) * 8))
    span_scratch = scratch.take("span_rows", (n_parts, width + 8))
    work = None if lighting is None else scratch.take("lighting_rows", (n_parts, W_ROWS * COLUMNS))
    run_parts(_draw_part, n_parts, PartQueue(n_bands), band_rows, bin_lo, bin_hi, bin_tris, screen, fixed,
              extra_screen, extra_fixed, channels, channels_back, extra_channels, extra_channels_back, draw_tris,
              draw_face, draw_facing, draw_rows, perspective, visibility_pass, depths, tri_ids, counters, gbufs, banded,
              direct, framebuffer_rows, image, background, channel_scratch, span_scratch, lighting, work, resolving)


def _draw_part(part, n_parts, bands, band_rows, bin_lo, bin_hi, bin_tris, screen, fixed, extra_screen, extra_fixed,
               channels, channels_back, extra_channels, extra_channels_back, draw_tris, draw_face, draw_facing,
               draw_rows, perspective, visibility_pass, depths, tri_ids, counters, gbufs, banded, direct,
               framebuffer_rows, image, background, channel_scratch, span_scratch, lighting, work, resolving):
    """The bands of the frame that `bands` (a workers.PartQueue) hands this part, in turn until none is left
    (polyshade.workers.run_parts runs the parts on their threads; the kernels release the GIL).

    band_rows: (n_bands + 1,) int64, band b is rows [band_rows[b], band_rows[b + 1]).
    bin_lo, bin_hi (n_bands,) int64, bin_tris: band b walks the triangles bin_tris[bin_lo[b]:bin_hi[b]]
    (bin_triangles' lists, or every triangle). gbufs: (1, H, C, W), the whole frame's G-buffer, or
    with `banded` (n_parts, rows, C, W), a band G-buffer per part (gbufs[part] holds the band being
    drawn); tri_ids the same, (1, H, W) or (n_parts, rows, W) int32; depths: the frame's (H, W)
    depth buffer, or with `banded` (n_parts, rows, W), a band's per part. direct, framebuffer_rows
    (H, 3W) uint8 (image's rows, flat), background: raster_rows'
    direct_rgb, rgb_8bit, background. lighting: None, or phong_rows' arguments normal_at ...
    normal_out (image, (H, W, 3) uint8, is its out_8bit): light each band right after drawing it.
    resolving: None, or (how, colors, colors_8bit, quantized, out), shade.resolve_band's: resolve
    each band right after drawing it (image is its out_8bit). channel_scratch, span_scratch, work:
    (n_parts, ...), each part's rows. Other arguments as edgewalk.raster_rows'.

    A Python loop, calling the raster and shade kernels once a band (about 3 us a call, 0.3 ms for
    the 60 bands of a 1080p Phong frame): one kernel calling both compiled 3 s longer on a first
    run, because Numba optimises a kernel again with everything it calls linked in.
    """
    gbuf = gbufs[part if banded else 0]
    tri_id = tri_ids[part if banded else 0]
    depth_of_part = depths[part] if depths.ndim == 3 else None  # else the frame's, a band's rows at a time
    own, span_w = channel_scratch[part], span_scratch[part]
    if lighting is not None:
        normal_at, position_at, color_at, colors, face_normals, material, lights, quantized, out, normal_out = lighting
        want_normal = normal_out is not None
        normal_out = normal_out if want_normal else _NO_NORMALS
        lit_rows = work[part]  # phong_rows' working rows
    for band in iter(bands.take, -1):
        row_lo = int(band_rows[band])
        row_hi = int(band_rows[band + 1])
        band_row0 = row_lo if banded else 0
        if depth_of_part is not None:
            depth = depth_of_part
        else:  # the frame's rows, as a view whose row 0 is band_row0 (a C-contiguous view)
            depth = depths[band_row0:] if banded else depths
        counters[band] = raster_rows(row_lo, row_hi, bin_tris, bin_lo[band], bin_hi[band], screen, fixed, extra_screen,
                                     extra_fixed, channels, channels_back, extra_channels, extra_channels_back,
                                     draw_tris, draw_facing, draw_rows, perspective, visibility_pass, depth, tri_id,
                                     gbuf, band_row0, direct, background, framebuffer_rows, own, span_w)
        if lighting is not None:
            phong_rows(row_lo, row_hi, tri_id, gbuf, band_row0, normal_at, position_at, color_at, colors, draw_face,
                       draw_facing, face_normals, material, lights, background, quantized, out, image, want_normal,
                       normal_out, lit_rows)
        elif resolving is not None:
            # The band's rows as views from row 0 (resolve_band's one band of one: all their rows).
            how, colors, colors_8bit, quantized, out = resolving
            rows = row_hi - row_lo
            resolve_band(0, 1, how, tri_id[:rows], gbuf[:rows], 0, colors, colors_8bit, background, quantized,
                         out[row_lo:row_hi], image[row_lo:row_hi])


# Placeholders for the arguments a frame does not use.
_NO_FRAMEBUFFER = np.zeros((1, 1, 3), np.uint8)
_NO_FRAMEBUFFER_ROWS = np.zeros((1, 3), np.uint8)
_NO_BACKGROUND = np.zeros(3)
_NO_NORMALS = np.zeros((1, 1, 3))
_NO_FACES = np.zeros(0, np.int32)
