"""The wireframe overlay: the drawn triangles' edges, depth-tested against the rendered surface.

An edge lies on the surface it bounds, so its depth equals the surface's up to interpolation and the
half pixel between a line sample and the pixel centre. A line pixel is therefore drawn when the
line is no farther than the farthest surface depth within one pixel around it (background counts as
infinitely far): edges on the visible surface and silhouettes show, edges of hidden faces do not.
Lines are sampled every half pixel along their length with a square brush of the given width.
"""
import math

from .jit import njit


@njit(cache=True)
def _clip_segment(x0, y0, x1, y1, lo_x, lo_y, hi_x, hi_y):
    """Liang-Barsky: the parameter range [t0, t1] of the segment inside the box, or (1, 0) if none."""
    t0 = 0.0
    t1 = 1.0
    dx = x1 - x0
    dy = y1 - y0
    for p, q in ((-dx, x0 - lo_x), (dx, hi_x - x0), (-dy, y0 - lo_y), (dy, hi_y - y0)):
        if p == 0.0:
            if q < 0.0:
                return 1.0, 0.0
        else:
            r = q / p
            if p < 0.0:
                t0 = max(t0, r)
            else:
                t1 = min(t1, r)
    return t0, t1


@njit(cache=True)
def _draw_line(x0, y0, z0, x1, y1, z1, half_width, depth, color, out):
    height, width = depth.shape
    t0, t1 = _clip_segment(x0, y0, x1, y1, -half_width - 1.0, -half_width - 1.0,
                           width + half_width + 1.0, height + half_width + 1.0)
    if t0 > t1:
        return
    xa, ya, za = x0 + t0 * (x1 - x0), y0 + t0 * (y1 - y0), z0 + t0 * (z1 - z0)
    xb, yb, zb = x0 + t1 * (x1 - x0), y0 + t1 * (y1 - y0), z0 + t1 * (z1 - z0)
    n = int(math.ceil(max(abs(xb - xa), abs(yb - ya)) * 2.0)) + 1
    for s in range(n + 1):
        f = s / n
        px = xa + f * (xb - xa)
        py = ya + f * (yb - ya)
        pz = za + f * (zb - za)   # z_ndc is affine along a line in screen space
        # Pixels whose centres lie in [p - half_width, p + half_width): exactly `width` of them per axis.
        i0 = max(int(math.ceil(px - half_width - 0.5)), 0)
        i1 = min(int(math.ceil(px + half_width - 0.5)), width)
        j0 = max(int(math.ceil(py - half_width - 0.5)), 0)
        j1 = min(int(math.ceil(py + half_width - 0.5)), height)
        for j in range(j0, j1):
            for i in range(i0, i1):
                farthest = -math.inf
                for jj in range(max(j - 1, 0), min(j + 2, height)):
                    for ii in range(max(i - 1, 0), min(i + 2, width)):
                        farthest = max(farthest, depth[jj, ii])
                if pz <= farthest:
                    out[j, i, 0] = color[0]
                    out[j, i, 1] = color[1]
                    out[j, i, 2] = color[2]


@njit(cache=True)
def draw_wireframe(screen, extra_screen, triangles, draw_tris, draw_face, depth, color, line_width, out):
    """Overlay the edges of every draw triangle on `out` (H, W, 3), in draw order (deterministic).

    screen / extra_screen: (k, 4) / (e, 4) [x_screen, y_screen, z_ndc, 1/w] of mesh / clipper
    vertices (draw_tris index k + i is extra vertex i). triangles: the mesh's (m, 3) faces,
    draw_face: (T,) each draw triangle's face: a face drawn whole is outlined from its own corners,
    in its winding (the draw list holds them sorted by y), so that each edge is walked in the
    direction it always was. depth: (H, W) the frame's depth buffer.
    color: (3,) linear RGB. line_width: pixels. The diagonals inside a clipped triangle's fan are
    not drawn: only the clipped polygon's outline, as OpenGL's line mode shows it.
    """
    n_mesh = screen.shape[0]
    n_draw = draw_tris.shape[0]
    half_width = line_width / 2.0
    for t in range(n_draw):
        a = draw_tris[t, 0]
        b = draw_tris[t, 1]
        c = draw_tris[t, 2]
        clipped = a >= n_mesh
        if not clipped:
            face = draw_face[t]
            a = triangles[face, 0]
            b = triangles[face, 1]
            c = triangles[face, 2]
        # A clipped polygon is the fan (first, first + v, first + v + 1): its edge (first, first + v)
        # is an outline edge only for v = 1, and (first + v + 1, first) only for the fan's last piece.
        last_piece = t + 1 == n_draw or draw_tris[t + 1, 0] != a
        for p, q, outline in ((a, b, (not clipped) or b == a + 1), (b, c, True), (c, a, (not clipped) or last_piece)):
            if not outline:
                continue
            sp = screen if p < n_mesh else extra_screen
            sq = screen if q < n_mesh else extra_screen
            ip = p if p < n_mesh else p - n_mesh
            iq = q if q < n_mesh else q - n_mesh
            _draw_line(sp[ip, 0], sp[ip, 1], sp[ip, 2], sq[iq, 0], sq[iq, 1], sq[iq, 2],
                       half_width, depth, color, out)
