"""render(): run the stages of one frame, allocate its buffers, collect its statistics.

Pure-Python orchestration over the kernels in polyshade.kernels; every array handed to a kernel is
C-contiguous float64 / int32 / int8 / uint8 so that each kernel compiles exactly once.
"""
import time
import weakref
from dataclasses import dataclass, field

import numba
import numpy as np

from .camera import view_projection
from .errors import SceneError
from .image import to_output
from .kernels import clip as clip_kernels
from .kernels.edgewalk import rasterize
from .kernels.lighting import illuminate_points, pack_lighting
from .kernels import shade as shade_kernels
from .scene import resolve_camera

_CHANNELS = {"none": 0, "flat": 0, "gouraud": 3, "phong": 6}


@dataclass
class Frame:
    """Everything one render produced.

    intensity: (H, W, 3) float64 linear RGB, unclamped, background where not covered.
    coverage: (H, W) bool. depth: (H, W) float64 z_ndc of the visible surface (inf where not covered).
    camera: the resolved camera (auto-framing made explicit). stats: counts and per-stage seconds.
    """

    intensity: np.ndarray
    coverage: np.ndarray
    depth: np.ndarray
    camera: object
    stats: dict = field(default_factory=dict)


class _StageTimer:
    def __init__(self):
        self.seconds = {}
        self._last = time.perf_counter()

    def lap(self, stage):
        now = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + now - self._last
        self._last = now


# Per-ShadingMesh arrays that depend only on the mesh: built on first use, dropped with the mesh.
# Keyed by identity (a ShadingMesh holds arrays and is not meant to be compared by value).
_phong_channel_cache = {}


def _phong_channels(shading):
    """(k, 6) float64 [normal | position] per shading vertex, built once per ShadingMesh."""
    key = id(shading)
    channels = _phong_channel_cache.get(key)
    if channels is None:
        channels = np.ascontiguousarray(np.hstack([shading.normals, shading.positions]))
        channels.flags.writeable = False
        _phong_channel_cache[key] = channels
        weakref.finalize(shading, _phong_channel_cache.pop, key, None)
    return channels


def render_frame(mesh, scene, threads=None):
    """Render `mesh` (a polyshade.Mesh) as `scene` (a polyshade.Scene) describes. Returns a Frame."""
    if mesh.triangles.shape[0] == 0:
        raise SceneError(f"{mesh.path}: the mesh has no triangles to draw")
    if threads is not None:
        numba.set_num_threads(int(threads))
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

    # 2. vertex stage: clip-space positions.
    vp = view_projection(camera, width, height)
    clip = np.empty((n_vertices, 4))
    np.matmul(positions, vp[:, :3].T, out=clip)
    clip += vp[:, 3]
    screen = np.empty((n_vertices, 4))
    outcode = np.empty(n_vertices, np.uint8)
    gx, gy = clip_kernels.guard_factors(width, height)
    clip_kernels.project_vertices(clip, width, height, gx, gy, screen, outcode)
    timer.lap("transform")

    # 3. triangle stage: cull, clip, draw list.
    n_faces = triangles.shape[0]
    status = np.empty(n_faces, np.int8)
    facing = np.empty(n_faces, np.int8)
    clip_kernels.classify_triangles(clip, screen, outcode, triangles, cull_back, width, height, status, facing)
    clipped = np.flatnonzero(status == clip_kernels.ST_CLIP).astype(np.int64)
    n_clip = clipped.shape[0]
    extra_screen = np.empty((clip_kernels.MAX_POLY * n_clip, 4))
    extra_weights = np.empty((clip_kernels.MAX_POLY * n_clip, 3))
    extra_source = np.empty(clip_kernels.MAX_POLY * n_clip, np.int64)
    piece_count = np.zeros(n_clip, np.int64)
    pieces = np.empty(((clip_kernels.MAX_POLY - 2) * n_clip, 3), np.int64)
    n_extra, n_pieces = 0, 0
    if n_clip:
        n_extra, n_pieces = clip_kernels.clip_triangles(
            clip, triangles, clipped, scene.perspective_correct, width, height, gx, gy,
            extra_screen, extra_weights, extra_source, piece_count, pieces)
    extra_screen = extra_screen[:n_extra]
    extra_weights = extra_weights[:n_extra]
    extra_source = extra_source[:n_extra]
    counts = (status == clip_kernels.ST_DRAW).astype(np.int64)
    counts[clipped] = piece_count
    offsets = np.zeros(n_faces, np.int64)
    np.cumsum(counts[:-1], out=offsets[1:])
    n_draw = int(counts.sum())
    clip_slot = np.full(n_faces, -1, np.int64)
    clip_slot[clipped] = np.arange(n_clip)
    piece_offsets = np.zeros(n_clip + 1, np.int64)
    np.cumsum(piece_count, out=piece_offsets[1:])
    draw_tris = np.empty((n_draw, 3), np.int32)
    draw_face = np.empty(n_draw, np.int32)
    draw_facing = np.empty(n_draw, np.int8)
    clip_kernels.build_draw_list(triangles, status, facing, offsets, clip_slot, piece_offsets, pieces,
                                 n_vertices, draw_tris, draw_face, draw_facing)
    timer.lap("clip_cull")

    # Per-vertex channels the mode interpolates.
    material, lights = pack_lighting(scene, np.asarray(camera.eye, dtype=np.float64))
    n_channels = _CHANNELS[mode]
    two_sided = bool((draw_facing < 0).any())
    if mode == "gouraud":
        channels = np.empty((n_vertices, 3))
        illuminate_points(positions, shading.normals, False, material, lights, True, channels)
        if two_sided:
            channels_back = np.empty((n_vertices, 3))
            illuminate_points(positions, shading.normals, True, material, lights, True, channels_back)
        else:
            channels_back = channels
    elif mode == "phong":
        channels = _phong_channels(shading)
        channels_back = channels
    else:
        channels = np.empty((n_vertices, 0))
        channels_back = channels
    extra_channels = np.empty((n_extra, n_channels))
    clip_kernels.interpolate_extra(channels, triangles, extra_source, extra_weights, extra_channels)
    if channels_back is channels:
        extra_channels_back = extra_channels
    else:
        extra_channels_back = np.empty((n_extra, n_channels))
        clip_kernels.interpolate_extra(channels_back, triangles, extra_source, extra_weights, extra_channels_back)
    timer.lap("vertex_shade")

    # 4. raster stage.
    n_bands = max(1, min(numba.get_num_threads(), height))
    depth = np.full((height, width), np.inf)
    tri_id = np.full((height, width), -1, np.int32)
    gbuf = np.empty((height, width, n_channels))
    counters = np.zeros((n_bands, 2), np.int64)
    rasterize(screen, extra_screen, channels, channels_back, extra_channels, extra_channels_back,
              draw_tris, draw_facing, scene.perspective_correct, n_bands, depth, tri_id, gbuf, counters)
    timer.lap("raster")

    # 5. shade stage: every pixel written once.
    coverage = tri_id >= 0
    intensity = np.empty((height, width, 3))
    if mode == "flat":
        how, colors = shade_kernels.RESOLVE_TABLE, _flat_colors(shading, draw_face, draw_facing, material, lights)
    else:
        how = {"none": shade_kernels.RESOLVE_CONSTANT, "gouraud": shade_kernels.RESOLVE_COPY,
               "phong": shade_kernels.RESOLVE_PHONG}[mode]
        colors = np.array([scene.material.color], dtype=np.float64)
    shade_kernels.resolve(how, tri_id, gbuf, colors, draw_face, draw_facing, shading.face_normals,
                          material, lights, np.asarray(scene.background, dtype=np.float64), intensity)
    timer.lap("shade")

    n_status = np.bincount(status, minlength=clip_kernels.N_STATUS)
    covered = int(coverage.sum())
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
        "threads": int(numba.get_num_threads()),
        "seconds": timer.seconds,
    }
    return Frame(intensity=intensity, coverage=coverage, depth=depth, camera=camera, stats=stats)


def _flat_colors(shading, draw_face, draw_facing, material, lights):
    """(T, 3) intensity of each draw triangle: the model at its face's centroid with the face normal."""
    tris = shading.triangles[draw_face]
    centroids = np.ascontiguousarray(shading.positions[tris].mean(axis=1))
    normals = np.ascontiguousarray(shading.face_normals[draw_face] * draw_facing[:, None])
    # Read-only like the mesh arrays Gouraud passes, so that the kernel compiles once.
    centroids.flags.writeable = False
    normals.flags.writeable = False
    colors = np.empty((draw_face.shape[0], 3))
    illuminate_points(centroids, normals, False, material, lights, False, colors)
    return colors


def render(mesh, scene, *, alpha=False, float_output=False, threads=None):
    """Render `mesh` as `scene` describes and return the image.

    Returns (H, W, 3) uint8 RGB quantised as SPEC.md says (floor(clamp(I, 0, 1) * 255 + 0.5), sRGB
    when scene.srgb), or (H, W, 4) RGBA with alpha 255 where covered when `alpha`; with
    `float_output`, (H, W, 3|4) float64 linear intensities, unclamped (alpha 1.0 / 0.0).
    `threads` sets Numba's thread count (default: all cores); the image does not depend on it.
    """
    frame = render_frame(mesh, scene, threads=threads)
    return to_output(frame.intensity, frame.coverage, alpha=alpha, float_output=float_output, srgb=scene.srgb)
