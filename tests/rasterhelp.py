"""Test helpers: drive the edge walker directly with screen-space triangles, and the oracles it is
checked against (an exact integer edge-function coverage test and exact barycentric evaluation)."""
import numpy as np

from polyshade.kernels.bands import rasterize
from polyshade.kernels.edgewalk import HALF, SUBPIXEL, empty_depth_to_inf


def snap_np(coords):
    """The rasterizer's snapping, in numpy: pixels -> int64 fixed point (halves up)."""
    return np.floor(np.asarray(coords, dtype=np.float64) * SUBPIXEL + 0.5).astype(np.int64)


def raster(xy, tris, width, height, z=None, inv_w=None, channels=None, perspective=True, n_bands=1,
           facing=None, channels_back=None, visibility_pass=False):
    """Rasterize screen-space triangles. xy: (k, 2) pixels; tris: (T, 3). Returns (depth, tri_id, gbuf,
    counters), gbuf as an (H, W, C) view of the edge walker's planar (H, C, W) buffer, depth +inf
    where nothing was drawn (as Frame.depth)."""
    xy = np.asarray(xy, dtype=np.float64)
    k = xy.shape[0]
    screen = np.zeros((k, 4))
    screen[:, :2] = xy
    screen[:, 2] = 0.0 if z is None else z
    screen[:, 3] = 1.0 if inv_w is None else inv_w
    channels = np.zeros((k, 0)) if channels is None else np.ascontiguousarray(channels, dtype=np.float64)
    channels_back = channels if channels_back is None else np.ascontiguousarray(channels_back, dtype=np.float64)
    n_channels = channels.shape[1]
    assert n_channels % 3 == 0, "the edge walker interpolates channels in threes"
    tris = np.ascontiguousarray(tris, dtype=np.int32)
    facing = np.ones(tris.shape[0], np.int8) if facing is None else np.asarray(facing, np.int8)
    depth = np.full((height, width), np.inf)
    tri_id = np.full((height, width), -1, np.int32)
    gbuf = np.zeros((height, n_channels, width))
    counters = np.zeros((n_bands, 3), np.int64)
    fixed = snap_np(xy)
    # Each triangle's row range as the classifier gives it: rows whose centre lies in [min y, max y],
    # in fixed point (256 per pixel, centres at +128), clamped to the image.
    ys = fixed[tris, 1]
    rows = np.stack([-((ys.min(axis=1) - 128) // -256), -((ys.max(axis=1) - 128) // -256)], axis=1)
    draw_rows = np.clip(rows, 0, height).astype(np.int32)
    rasterize(screen, fixed, np.zeros((0, 4)), np.zeros((0, 2), np.int64), channels, channels_back,
              np.zeros((0, n_channels)), np.zeros((0, n_channels)), tris, facing, draw_rows, perspective,
              visibility_pass, n_bands, depth, tri_id, gbuf, counters)
    return empty_depth_to_inf(depth), tri_id, gbuf.transpose(0, 2, 1), counters


def brute_force_coverage(xy, width, height):
    """Pixel centres covered by one triangle under the top-left rule, by exact integer edge functions.

    Independent of the edge walker: orient the triangle so the interior has E > 0 for every edge
    E(p) = (b - a) x (p - a) (y down), then a centre on an edge (E == 0) counts when the edge is a
    top edge (horizontal, interior below) or a left edge (interior at larger x).
    """
    pts = snap_np(xy)
    a, b, c = pts
    area2 = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
    mask = np.zeros((height, width), bool)
    if area2 == 0:
        return mask
    if area2 < 0:
        b, c = c, b
    py, px = np.mgrid[0:height, 0:width].astype(np.int64)
    px = px * SUBPIXEL + HALF
    py = py * SUBPIXEL + HALF
    inside = np.ones((height, width), bool)
    for p, q in ((a, b), (b, c), (c, a)):
        dx, dy = q[0] - p[0], q[1] - p[1]
        e = dx * (py - p[1]) - dy * (px - p[0])
        top_left = dy < 0 or (dy == 0 and dx > 0)
        inside &= (e > 0) | ((e == 0) if top_left else False)
    return inside


def barycentric_at_centres(xy, width, height):
    """(H, W, 3) float64 barycentric coordinates of every pixel centre in the snapped triangle."""
    p = snap_np(xy).astype(np.float64) / SUBPIXEL
    (x0, y0), (x1, y1), (x2, y2) = p
    py, px = np.mgrid[0:height, 0:width] + 0.5
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    l1 = ((px - x0) * (y2 - y0) - (x2 - x0) * (py - y0)) / area
    l2 = ((x1 - x0) * (py - y0) - (px - x0) * (y1 - y0)) / area
    return np.stack([1.0 - l1 - l2, l1, l2], axis=-1)
