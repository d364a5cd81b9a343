"""render(): run the stages of one frame, allocate its buffers, collect its statistics.

Pure-Python orchestration over the kernels in polyshade.kernels; every array handed to a kernel is
C-contiguous float64 / int32 / int8 / uint8 so that each kernel compiles exactly once.
"""
import time
import weakref
from dataclasses import dataclass, field

import numpy as np

from . import precompile, scratch, workers
from .camera import view_projection
from .errors import MeshError, SceneError
from .image import quantize, to_output
from .kernels import bands
from .kernels import clip as clip_kernels
from .kernels.edgewalk import empty_depth_to_inf
from .kernels.lines import draw_wireframe
from .kernels.lighting import EVERY_POINT, NO_LEVELS, illuminate_points, material_color, pack_lighting
from .kernels import shade as shade_kernels
from .scene import resolve_camera



@dataclass
class Frame:
    """Everything one render produced.

    intensity: (H, W, 3) float64 linear RGB, unclamped, background where not covered.
    depth: (H, W) float64 z_ndc of the visible surface (+inf where not covered; at most 1 where
    covered: the edge walker draws no sample beyond the far plane). The edge walker leaves
    edgewalk.EMPTY_DEPTH where nothing was drawn (a fill that is a memset); it becomes +inf when
    `depth` is first read, so a render to an image file, which never reads it, makes no pass over it.
    coverage: (H, W) bool, depth <= 1, made on first use (at 1080p the pass over the frame's depth
    was 4-5% of an ico7 Gouraud frame). Both are None when render_frame was asked for
    keep_depth=False.
    camera: the resolved camera (auto-framing made explicit). stats: counts and per-stage seconds
    (for Phong the "raster" stage includes the lighting: kernels/bands.py draws and lights each band
    in turn, and "shade" is what follows).
    normal: (H, W, 3) float64 unit world-space normal of the visible surface, as the mode shades it
    (flat: the face normal; else the interpolated vertex normal), flipped on visible back faces,
    zeros where not covered; only when render_frame was asked for aovs=("normal",).
    image: (H, W, 3) uint8, SPEC's quantised RGB, instead of intensity (then None) when render_frame
    was asked for output="uint8".
    """

    intensity: np.ndarray | None
    _depth: np.ndarray = field(repr=False)
    camera: object
    stats: dict = field(default_factory=dict)
    normal: np.ndarray | None = None
    image: np.ndarray | None = None
    _coverage: np.ndarray | None = field(default=None, repr=False, compare=False)
    _depth_is_final: bool = field(default=False, repr=False, compare=False)

    @property
    def depth(self) -> np.ndarray | None:
        if not self._depth_is_final and self._depth is not None:
            empty_depth_to_inf(self._depth)
            self._depth_is_final = True
        return self._depth

    @property
    def coverage(self) -> np.ndarray | None:
        if self._coverage is None and self._depth is not None:
            self._coverage = self._depth <= 1.0  # before or after empty_depth_to_inf
        return self._coverage


class _StageTimer:
    def __init__(self):
        self.seconds = {}
        self._last = time.perf_counter()

    def lap(self, stage):
        now = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + now - self._last
        self._last = now


class _ChannelLayout:
    """Which per-vertex quantities a frame interpolates, and where each sits in a vertex's channels.

    gouraud: lit RGB; phong: normal and world position; vertex colours add the surface colour
    (none, phong; flat and gouraud use them at the centroid / vertex); the normal output adds the
    normal where the mode does not interpolate it already (flat uses its face normals).
    An offset of -1 means the quantity is not interpolated.
    """

    def __init__(self, mode, vertex_colors, normal_aov):
        size = 0

        def take(n):
            nonlocal size
            size += n
            return size - n

        self.copy_from = take(3) if mode == "gouraud" else -1
        self.normal = take(3) if mode == "phong" or (normal_aov and mode != "flat") else -1
        self.position = take(3) if mode == "phong" else -1
        self.color = take(3) if vertex_colors and mode in ("none", "phong") else -1
        if mode == "none" and self.color >= 0:
            self.copy_from = self.color
        self.size = size
        self.key = (mode, vertex_colors, normal_aov)


# Per-ShadingMesh channel arrays that depend only on the mesh (normals, positions, colours): built on
# first use, dropped with the mesh. Keyed by identity (a ShadingMesh holds arrays, it is not compared
# by value) and by layout.
_static_channel_cache = {}


def _readonly(array):
    """The array, marked read-only like the mesh's arrays: Numba types read-only arrays apart, and
    passing every kernel input the same way keeps each kernel to one compiled signature."""
    array.flags.writeable = False
    return array


def _vertex_channels(layout, shading, surface_colors, two_sided, material, lights, used_vertices):
    """(channels, channels_back): (k, layout.size) float64 per shading vertex, front and back faces.

    used_vertices: (k,) uint8, the vertices drawn faces use (Gouraud lights only those; the rows of
    the others are left unset and never read), or EVERY_POINT.
    """
    if layout.copy_from >= 0 and layout.copy_from != layout.color:  # gouraud: lit per frame
        def lit_channels(flip):
            k = shading.positions.shape[0]
            channels = scratch.take("channels_back" if flip else "channels", (k, layout.size))
            lit = channels if layout.size == 3 else scratch.take("lit", (k, 3))
            illuminate_points(shading.positions, shading.normals, surface_colors, flip, material, lights, True,
                              used_vertices, lit)
            if lit is not channels:
                channels[:, 0:3] = lit
            if layout.normal >= 0:
                channels[:, layout.normal:layout.normal + 3] = shading.normals
            return _readonly(channels)

        front = lit_channels(False)
        return front, (lit_channels(True) if two_sided else front)
    key = (id(shading), layout.key)
    channels = _static_channel_cache.get(key)
    if channels is None:
        channels = np.empty((shading.positions.shape[0], layout.size))
        for offset, values in ((layout.normal, shading.normals), (layout.position, shading.positions),
                               (layout.color, shading.colors)):
            if offset >= 0:
                channels[:, offset:offset + 3] = values
        _static_channel_cache[key] = _readonly(channels)
        weakref.finalize(shading, _static_channel_cache.pop, key, None)
    return channels, channels


AOVS = ("normal",)

# Above this estimated depth complexity (the drawn faces' summed screen area over their bounding
# box's) the edge walker first resolves visibility and then interpolates the channels of visible
# fragments only, instead of writing them for every fragment that passes the depth test, unless
# the faces come front to back (_drawn_front_to_back). benchmarks/results/visibility.md measures
# where that starts to pay.
VISIBILITY_PASS_DEPTH_COMPLEXITY = 2.5
# "auto" decides per frame as above; "always" / "never" force it (benchmarks.visibility compares them).
VISIBILITY_PASS = "auto"
CLASSIFY_CHUNKS = 16

# The raster stage's work estimate (see _render): a drawn triangle's set-up counts as this many
# covered pixels, and a band gets at least this much work (below it, fewer bands than threads).
RASTER_SETUP_PIXELS = 20
MIN_RASTER_WORK_PER_BAND = 65536
# Cache-sized bands under overdraw (_cache_bands): above this depth complexity, bands of at most
# BAND_CACHE_BYTES of buffers each, as long as every band's scan of the draw list (a triangle
# skipped counts as BAND_SCAN_PIXELS pixels of work) stays a small part of the raster work.
CACHE_BANDS_DEPTH_COMPLEXITY = 1.5
BAND_CACHE_BYTES = 2 * 1024 * 1024
BAND_SCAN_PIXELS = 50
# Direct Gouraud (and none and flat without channels) whose depth is not kept (render_frame's
# keep_depth=False) is drawn in Phong's bands, each with a depth buffer of its own in the cache
# (none and flat: and ids, each band resolved right after it is drawn), when the frame has at
# least this many pixels a drawn triangle: the frame's depth buffer (8 bytes a pixel, filled and
# written back to memory) then costs more than what the bands add a triangle (binning, set-up
# again where a band edge cuts it). Raster stage, alternated with the frame's depth kept (st3.py, min of 10-20):
# ico6 at 3840x2160 (200 pixels a triangle), two threads, 21.5-22.0 -> 14.0-14.4 ms; ico7 at
# 1080p (19), two threads 8.4-8.9 -> 7.8-8.3 ms, one thread 15.8-16.1 -> 15.2-15.3 ms; ico8 at
# 1080p (4.8), slower: two threads 16.2-17.3 -> 17.1-17.7 ms, one thread 31.1 -> 33.1-34.2 ms.
BANDED_DIRECT_PIXELS_PER_TRIANGLE = 10


def _depth_complexity(chunk_extent):
    """Estimated overdraw of the faces to draw, from classify_triangles' per-chunk extents: their
    summed screen area over the area of their joint bounding box (0.0 when nothing is drawn)."""
    area = float(chunk_extent[:, clip_kernels.EXTENT_AREA].sum())
    filled = chunk_extent[:, clip_kernels.EXTENT_COL0] < chunk_extent[:, clip_kernels.EXTENT_COL1]
    if not filled.any():
        return 0.0
    box = chunk_extent[filled]
    cols = box[:, clip_kernels.EXTENT_COL1].max() - box[:, clip_kernels.EXTENT_COL0].min()
    rows = box[:, clip_kernels.EXTENT_ROW1].max() - box[:, clip_kernels.EXTENT_ROW0].min()
    return area / (cols * rows)


def _cache_bands(depth_complexity, width, height, n_channels, n_draw, raster_work):
    """How many row bands keep a band's buffers in the cache while its pixels are drawn over.

    Under overdraw every layer sweeps the same pixels again; a band whose depth, triangle-id and
    channel rows (8 + 4 + 8 * channels bytes a pixel) fit in BAND_CACHE_BYTES is swept from the
    cache instead of memory. Measured on 32 layers at 1080p, alternated with bands off: once
    78-81 against 112 ms (gouraud raster stage, one thread), later equal on one thread and 8-16%
    faster on two (whole frames, none / flat / phong): the gain depends on how much of the shared
    cache the machine's other work leaves. Each band reads the whole draw list to find its triangles, so
    the bands stay few enough for that scan to cost a small part of the pixels' work. 1 when the
    faces barely overlap.
    """
    if depth_complexity <= CACHE_BANDS_DEPTH_COMPLEXITY:
        return 1
    rows = max(1, BAND_CACHE_BYTES // (width * (12 + 8 * n_channels)))
    wanted = -(-height // rows)
    affordable = int(raster_work // (BAND_SCAN_PIXELS * max(n_draw, 1)))
    return max(1, min(wanted, affordable))


def _drawn_front_to_back(chunk_counts, chunk_extent):
    """Whether the faces to draw get farther along the draw order: the mean depth of the later half of
    them (by classify_triangles' chunks) exceeds the earlier half's. Then the depth test already
    rejects most hidden fragments before their channels are written, and a visibility sweep only
    adds a walk (measured 1.04-1.3 times slower on layers drawn front to back)."""
    drawn = chunk_counts[:, clip_kernels.ST_DRAW].astype(np.float64)
    depth = chunk_extent[:, clip_kernels.EXTENT_DEPTH]
    half = len(drawn) // 2
    early, late = drawn[:half].sum(), drawn[half:].sum()
    if early == 0 or late == 0:
        return False
    return bool(depth[half:].sum() / late > depth[:half].sum() / early)


# The clipped-face list of a frame that clips nothing.
_NO_FACES = np.empty(0, np.int64)


def render_frame(mesh, scene, threads=None, aovs=(), output="float", keep_depth=True):
    """Render `mesh` (a polyshade.Mesh) as `scene` (a polyshade.Scene) describes. Returns a Frame.

    aovs: extra outputs to compute besides intensity, coverage and depth: any of AOVS.
    output: "float" gives Frame.intensity (linear, unclamped); "uint8" gives Frame.image, quantised
    as the pixels are resolved (no float image is made: the fast path of render()). sRGB output
    needs "float" (render() takes care of that).
    keep_depth: False when the caller needs neither Frame.depth nor Frame.coverage (both are then
    None), as for an image written to a file: a Phong frame (and a Gouraud, none or flat one with
    few triangles for its pixels, BANDED_DIRECT_PIXELS_PER_TRIANGLE, without the wireframe or the
    normal output) then keeps its depth buffer only a band at a time, in the cache, instead of
    filling and writing the frame's (16 MB at 1080p).
    """
    if output not in ("float", "uint8"):
        raise SceneError(f"unknown output type {output!r}; choose float or uint8")
    quantized = output == "uint8"
    if quantized and scene.srgb:
        raise SceneError("the uint8 output path has no sRGB encoding; render with output='float'")
    if mesh.triangles.shape[0] == 0:
        raise MeshError(f"{mesh.path}: the mesh has no triangles to draw")
    unknown = set(aovs) - set(AOVS)
    if unknown:
        raise SceneError(f"unknown output {sorted(unknown)[0]!r}; choose from {', '.join(AOVS)}")
    if scene.vertex_colors and mesh.vertex_colors is None:
        raise MeshError(f"{mesh.path}: the mesh has no vertex colours (vertex_colors needs them)")
    precompile.ensure_compiled()  # a first run on a cold cache: on two cores (once per process)
    with workers.threads(threads):  # this frame only, this calling thread only
        return _render(mesh, scene, aovs, quantized, keep_depth)


def _render(mesh, scene, aovs, quantized, keep_depth):
    """render_frame's stages, on validated arguments."""
    timer = _StageTimer()
    width, height = scene.width, scene.height
    mode = scene.mode
    camera = resolve_camera(scene.camera, *mesh.bounds)
    closed = bool(mesh.closed)
    cull_back = scene.cull == "back" or (scene.cull == "auto" and closed)
    shading = mesh.shading(scene.normals, scene.crease_angle, orient_outward=(scene.cull == "auto"))
    positions = shading.positions
    triangles = shading.triangles
    n_vertices = positions.shape[0]
    timer.lap("prepare")

    # 2. vertex stage: screen positions and outcodes.
    vp = view_projection(camera, width, height)
    screen = scratch.take("screen", (n_vertices, 4))
    fixed = scratch.take("fixed", (n_vertices, 2), np.int64)
    outcode = scratch.take("outcode", n_vertices, np.uint8)
    gx, gy = clip_kernels.guard_factors(width, height)
    outcodes = clip_kernels.project_vertices(positions, vp, width, height, gx, gy, screen, fixed, outcode)
    timer.lap("transform")

    # 3. triangle stage: cull, clip, draw list.
    n_faces = triangles.shape[0]
    # A frame in which no face needs clipping (no vertex in front of the near plane or outside the
    # guard band, the usual case) gets its draw list from classify_triangles directly; else
    # classify_triangles sorts the faces by status, the clipper cuts those it must and
    # build_draw_list writes the list with their pieces in place.
    emit = not outcodes & (clip_kernels.OUT_NEAR | clip_kernels.OUT_GUARD)
    status = scratch.take("status", 0 if emit else n_faces, np.int8)
    facing = scratch.take("facing", 0 if emit else n_faces, np.int8)
    face_rows = scratch.take("face_rows", (0 if emit else n_faces, 2), np.int32)
    # A fixed number of chunks (enough to balance two to eight threads), so that the overdraw
    # estimate and the visibility-pass decision do not depend on the thread count.
    n_chunks = max(1, min(CLASSIFY_CHUNKS, n_faces))
    chunk_counts = np.empty((n_chunks, clip_kernels.COUNT_STRIDE), np.int64)
    chunk_extent = np.empty((n_chunks, clip_kernels.COUNT_STRIDE))
    # Raster work by rows, to split the rows between threads when each thread draws one band (one
    # thread: not needed; Phong: never, its bands are always the cache-sized ones, taken in turn).
    # It was 6% of ico7's classification at 1080p (the classifier alone, one part, 200 alternated pairs).
    wants_row_work = workers.current_threads() > 1 and mode != "phong"
    chunk_row_work = np.empty((n_chunks, clip_kernels.ROW_BINS if wants_row_work else 0))
    bin_shift = clip_kernels.row_bin_shift(height)
    # Gouraud lights only the vertices that drawn faces use (half of a closed mesh's, once back faces
    # are culled).
    used_vertices = scratch.take("used_vertices", n_vertices, np.uint8) if mode == "gouraud" else EVERY_POINT
    draw_list = None
    if emit:
        draw_list = (scratch.take("draw_tris", (n_faces, 3), np.int32), scratch.take("draw_face", n_faces, np.int32),
                     scratch.take("draw_facing", n_faces, np.int8), scratch.take("draw_rows", (n_faces, 2), np.int32))
        if used_vertices.shape[0]:
            used_vertices.fill(0)
    emitted = clip_kernels.classify_triangles(
        positions, vp, screen, fixed, outcode, triangles, cull_back, width, height, n_chunks, status, facing, face_rows,
        chunk_counts, chunk_extent, float(RASTER_SETUP_PIXELS), bin_shift, chunk_row_work, draw_list, used_vertices)
    n_status = chunk_counts[:, :clip_kernels.N_STATUS].sum(axis=0)
    n_clip = int(n_status[clip_kernels.ST_CLIP])
    n_extra_max = clip_kernels.MAX_POLY * n_clip
    extra_screen = scratch.take("extra_screen", (n_extra_max, 4))
    extra_fixed = scratch.take("extra_fixed", (n_extra_max, 2), np.int64)
    extra_weights = scratch.take("extra_weights", (n_extra_max, 3))
    extra_source = scratch.take("extra_source", n_extra_max, np.int64)
    n_extra, n_pieces = 0, 0
    if emit:
        n_draw, n_back_drawn = emitted
        draw_tris, draw_face, draw_facing, draw_rows = (array[:n_draw] for array in draw_list)
    else:
        clipped = np.flatnonzero(status == clip_kernels.ST_CLIP).astype(np.int64) if n_clip else _NO_FACES
        piece_count = scratch.take("piece_count", n_clip, np.int64)  # clip_triangles writes every entry
        pieces = scratch.take("pieces", ((clip_kernels.MAX_POLY - 2) * n_clip, 3), np.int64)
        if n_clip:
            n_extra, n_pieces = clip_kernels.clip_triangles(
                positions, vp, triangles, clipped, scene.perspective_correct, width, height, gx, gy,
                extra_screen, extra_fixed, extra_weights, extra_source, piece_count, pieces)
        n_draw = int(n_status[clip_kernels.ST_DRAW]) + n_pieces
        draw_tris = scratch.take("draw_tris", (n_draw, 3), np.int32)
        draw_face = scratch.take("draw_face", n_draw, np.int32)
        draw_facing = scratch.take("draw_facing", n_draw, np.int8)
        draw_rows = scratch.take("draw_rows", (n_draw, 2), np.int32)
        n_back_drawn = clip_kernels.build_draw_list(triangles, fixed, status, facing, face_rows, height, piece_count,
                                                    pieces, n_vertices, chunk_counts, draw_tris, draw_face,
                                                    draw_facing, draw_rows, used_vertices)
    extra_screen = extra_screen[:n_extra]
    extra_fixed = extra_fixed[:n_extra]
    extra_weights = extra_weights[:n_extra]
    extra_source = extra_source[:n_extra]
    timer.lap("clip_cull")

    # Per-vertex channels the mode interpolates (layout: see _ChannelLayout).
    material, lights = pack_lighting(scene, np.asarray(camera.eye, dtype=np.float64))
    layout = _ChannelLayout(mode, scene.vertex_colors, "normal" in aovs)
    two_sided = n_back_drawn > 0
    surface_colors = shading.colors if scene.vertex_colors else _readonly(material_color(material))
    channels, channels_back = _vertex_channels(layout, shading, surface_colors, two_sided, material, lights,
                                               used_vertices)
    n_channels = layout.size
    extra_channels = scratch.take("extra_channels", (n_extra, n_channels))
    extra_channels_back = (extra_channels if channels_back is channels
                           else scratch.take("extra_channels_back", (n_extra, n_channels)))
    if n_extra:  # only frames that clipped need it (and only they pay for compiling it)
        clip_kernels.interpolate_extra(channels, triangles, extra_source, extra_weights, extra_channels)
        if extra_channels_back is not extra_channels:
            clip_kernels.interpolate_extra(channels_back, triangles, extra_source, extra_weights,
                                           extra_channels_back)
    timer.lap("vertex_shade")

    # 4. raster stage.
    depth_complexity = _depth_complexity(chunk_extent)
    if VISIBILITY_PASS == "auto":
        visibility_pass = (n_channels > 0 and depth_complexity > VISIBILITY_PASS_DEPTH_COMPLEXITY
                           and not _drawn_front_to_back(chunk_counts, chunk_extent))
    else:
        visibility_pass = n_channels > 0 and VISIBILITY_PASS == "always"
    # Raster work: pixels the drawn faces cover (the classifier's area sum) and their set-up,
    # roughly 20 pixels' worth each; below two parts' minimum, one band (workers.parts_for).
    raster_work = float(chunk_extent[:, clip_kernels.EXTENT_AREA].sum()) + RASTER_SETUP_PIXELS * n_draw
    n_parts = min(height, workers.parts_for(int(raster_work), MIN_RASTER_WORK_PER_BAND))
    # Gouraud into the 8-bit framebuffer: the interpolated channels are the finished colour, so the
    # edge walker writes the pixels itself and no G-buffer is needed (nor a shade stage).
    direct = quantized and mode == "gouraud" and layout.copy_from == 0 and n_channels == 3
    # Phong: bands of rows drawn and lit in turn, each band's G-buffer in the cache (kernels/bands.py).
    # Direct Gouraud, and none / flat without channels, whose depth nobody reads: the same bands,
    # each with a depth buffer (and ids) of its own, resolved as soon as drawn, where that pays
    # (BANDED_DIRECT_PIXELS_PER_TRIANGLE) and the bands outnumber the parts (which then take them
    # in turn; fewer bands are split by work instead, below). The normal output and the wireframe
    # read the frame's ids and depth after the raster.
    resolved_in_bands = mode in ("none", "flat") and n_channels == 0
    cache_bands = -(-height // bands.rows_per_band(width, 0 if direct or resolved_in_bands else n_channels))
    banded = mode == "phong" or ((direct or resolved_in_bands) and not keep_depth and not scene.wireframe
                                 and "normal" not in aovs and cache_bands > n_parts
                                 and width * height >= BANDED_DIRECT_PIXELS_PER_TRIANGLE * n_draw)
    if banded:
        n_bands = max(n_parts, cache_bands)
    else:
        n_bands = max(n_parts, _cache_bands(depth_complexity, width, height, n_channels, n_draw, raster_work))
    n_bands = min(height, n_bands)
    # A band a part: rows split by the drawn faces' work, so that a mesh covering more rows in one
    # half of the image does not leave a thread waiting (the Phong bands and cache-sized bands are
    # many, and handed to whichever part is free: kernels/bands.py).
    band_rows = None
    if not banded and n_bands == n_parts > 1:
        band_rows = bands.work_balanced_bounds(chunk_row_work.sum(axis=0), 1 << bin_shift, height, n_bands)
    # The frame's depth buffer: handed out, or internal (the wireframe and the unbanded paths read
    # it after the raster), or none (the bands then keep theirs).
    if keep_depth:
        depth = scratch.take_output("depth", (height, width))
    elif banded and not scene.wireframe:
        depth = None
    else:
        depth = scratch.take("depth", (height, width))
    tri_id = scratch.take("tri_id", (0 if banded else height, width), np.int32)  # bands keep theirs
    gbuf = scratch.take("gbuf", (height, 0 if direct or banded else n_channels, width))
    counters = np.zeros((n_bands, 3), np.int64)
    if quantized:
        intensity, image = np.empty((1, 1, 3)), scratch.take_output("image", (height, width, 3), np.uint8)
    else:
        intensity, image = scratch.take_output("intensity", (height, width, 3)), np.empty((1, 1, 3), np.uint8)
    background = np.asarray(scene.background, dtype=np.float64)
    normal = scratch.take_output("normal", (height, width, 3)) if "normal" in aovs else None
    if banded and resolved_in_bands:
        how, colors, colors_8bit = _resolve_colors(mode, layout, shading, surface_colors, draw_face, draw_facing,
                                                   material, lights, quantized)
        timer.lap("shade")  # the flat colours are the shade stage's work, as they are unbanded
        bands.draw_resolved(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels,
                            extra_channels_back, draw_tris, draw_facing, draw_rows, scene.perspective_correct,
                            n_bands, n_parts, counters, how, colors, colors_8bit, background, quantized, intensity,
                            image)
    elif banded and direct:
        bands.draw_direct(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels,
                          extra_channels_back, draw_tris, draw_facing, draw_rows, scene.perspective_correct,
                          visibility_pass, n_bands, n_parts, counters, image, background)
    elif banded:
        # The raster stage's time then includes the lighting (the shade stage's work for Phong).
        bands.draw_phong(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels,
                         extra_channels_back, draw_tris, draw_face, draw_facing, draw_rows, scene.perspective_correct,
                         visibility_pass, n_bands, n_parts, depth, counters, layout.normal, layout.position,
                         layout.color, material_color(material), shading.face_normals, material, lights, background,
                         quantized, intensity, image, normal)
    else:
        bands.rasterize(screen, fixed, extra_screen, extra_fixed, channels, channels_back, extra_channels,
                        extra_channels_back, draw_tris, draw_facing, draw_rows, scene.perspective_correct,
                        visibility_pass, n_bands, depth, tri_id, gbuf, counters, image if direct else None,
                        background, n_parts, band_rows)
    timer.lap("raster")

    # 5. shade stage: every pixel written once (already, by the raster stage, for Phong and direct Gouraud).
    if not (direct or banded):
        how, colors, colors_8bit = _resolve_colors(mode, layout, shading, surface_colors, draw_face, draw_facing,
                                                   material, lights, quantized)
        shade_kernels.resolve(how, tri_id, gbuf, layout.copy_from, colors, colors_8bit, background, quantized,
                              intensity, image)
    if scene.wireframe:
        color = np.asarray(scene.wireframe_color, dtype=np.float64)
        if quantized:
            draw_wireframe(screen, extra_screen, triangles, draw_tris, draw_face, depth, quantize(color),
                           float(scene.wireframe_width), image)
        else:
            draw_wireframe(screen, extra_screen, triangles, draw_tris, draw_face, depth, color,
                           float(scene.wireframe_width), intensity)
    if normal is not None and not banded:
        shade_kernels.surface_normals(tri_id, gbuf, layout.normal, draw_face, draw_facing, shading.face_normals,
                                      normal)
    timer.lap("shade")

    covered = int(counters[:, 2].sum())
    stats = {
        "triangles_in": int(n_faces),
        "outside_view": int(n_status[clip_kernels.ST_OUTSIDE]),
        "back_face_culled": int(n_status[clip_kernels.ST_BACK]),
        "edge_on": int(n_status[clip_kernels.ST_EDGE_ON]),
        "no_pixel": int(n_status[clip_kernels.ST_NO_PIXEL]),
        "clipped": int(n_clip),
        "clip_pieces": int(n_pieces),
        "triangles_drawn": int(n_draw),
        "samples_covered": int(counters[:, 0].sum()),
        "samples_written": int(counters[:, 1].sum()),
        "pixels_covered": covered,
        "pixels_shaded": covered if mode == "phong" else 0,
        "overdraw": float(counters[:, 0].sum() / covered) if covered else 0.0,
        "depth_complexity_estimate": round(depth_complexity, 3),
        "visibility_pass": bool(visibility_pass),
        "threads": workers.current_threads(),
        "raster_bands": int(n_bands),
        "raster_parts": int(min(n_parts, n_bands)),
        "seconds": timer.seconds,
    }
    kept = depth if keep_depth else None
    if quantized:
        return Frame(intensity=None, _depth=kept, camera=camera, stats=stats, normal=normal, image=image)
    return Frame(intensity=intensity, _depth=kept, camera=camera, stats=stats, normal=normal)


def _resolve_colors(mode, layout, shading, surface_colors, draw_face, draw_facing, material, lights, quantized):
    """(how, colors, colors_8bit): shade.resolve's arguments for a frame of `mode` (flat: its faces'
    colours, _flat_colors; Gouraud, or vertex colours: the interpolated copy; none: the material)."""
    if mode == "flat":
        return (shade_kernels.RESOLVE_TABLE,
                *_flat_colors(shading, surface_colors, draw_face, draw_facing, material, lights, quantized))
    if layout.color >= 0 or mode == "gouraud":
        return shade_kernels.RESOLVE_COPY, material_color(material), NO_LEVELS
    return shade_kernels.RESOLVE_CONSTANT, material_color(material), NO_LEVELS


def _flat_colors(shading, surface_colors, draw_face, draw_facing, material, lights, quantized):
    """(colors, colors_8bit): (T, 3) float64 intensity of each draw triangle, the model at its face's
    centroid with the face normal (and, with vertex colours, the colour at the centroid: the mean of
    its corners' colours); (T, 3) uint8, their 8-bit levels when `quantized`, else NO_LEVELS. The
    centroids are gathered as they are lit (illuminate_points' faces), in parts on the threads."""
    n_draw = draw_face.shape[0]
    colors = scratch.take("flat_colors", (n_draw, 3))
    colors_8bit = scratch.take("flat_colors_8bit", (n_draw, 3), np.uint8) if quantized else NO_LEVELS
    illuminate_points(shading.positions, shading.face_normals, surface_colors, False, material, lights, False,
                      EVERY_POINT, colors, colors_8bit, faces=(shading.triangles, draw_face, draw_facing))
    return colors, colors_8bit


def render(mesh, scene, *, alpha=False, float_output=False, threads=None):
    """Render `mesh` as `scene` describes and return the image.

    Returns (H, W, 3) uint8 RGB quantised as SPEC.md says (floor(clamp(I, 0, 1) * 255 + 0.5), sRGB
    when scene.srgb), or (H, W, 4) RGBA with alpha 255 where covered when `alpha`; with
    `float_output`, (H, W, 3|4) float64 linear intensities, unclamped (alpha 1.0 / 0.0).
    `threads`: how many threads render (default: all cores, or NUMBA_NUM_THREADS when set); the image
    does not depend on it.
    """
    if not float_output and not scene.srgb:
        frame = render_frame(mesh, scene, threads=threads, output="uint8", keep_depth=alpha)
        if alpha:
            return np.concatenate([frame.image, np.where(frame.coverage, 255, 0).astype(np.uint8)[..., None]], axis=-1)
        return frame.image
    frame = render_frame(mesh, scene, threads=threads)
    return to_output(frame.intensity, frame.coverage, alpha=alpha, float_output=float_output, srgb=scene.srgb)
