"""The triangle stage: project vertices, cull, clip in clip space, and build the draw list.

Clip space is OpenGL's: a point is inside the view volume when -w <= x, y, z <= w. Triangles are
clipped against the near plane (z = -w) before the divide by w, so a triangle crossing the eye's
plane is drawn correctly where it is visible, and against a guard band far outside the image, so
screen coordinates stay small enough for the rasterizer's exact fixed-point edge walk. The far
plane is applied per sample by the rasterizer (z_ndc > 1 is not drawn), which gives the same
pixels as OpenGL's geometric far clip.

The result is a *draw list*: triangles in file order (a clipped triangle replaced in place by the
fan of its clipped polygon) whose vertex indices point into the mesh's vertices (index < k) or
into the extra vertices the clipper made (index k + e).
"""
import numpy as np
from .jit import njit

from ..workers import parts_for, run_parts

from .edgewalk import HALF, SUBPIXEL, ceil_div, snap
from .indexing import unsigned

# Vertex outcode bits.
OUT_NEAR = 1          # z < -w (or w <= 0): in front of the near plane, no valid projection
OUT_FAR = 2
OUT_LEFT = 4
OUT_RIGHT = 8
OUT_BOTTOM = 16
OUT_TOP = 32
OUT_GUARD = 64        # outside the guard band: the fixed-point coordinates would grow too large
OUT_VIEW = OUT_NEAR | OUT_FAR | OUT_LEFT | OUT_RIGHT | OUT_BOTTOM | OUT_TOP

# Guard band: how far beyond the image, in pixels, screen coordinates may lie before the triangle
# is clipped. With SUBPIXEL = 256 units a pixel, coordinates stay below 2**28 units and every
# product the edge walker forms stays below 2**59, far from int64 overflow.
GUARD_BAND_PX = 2 ** 19

# Triangle status codes written by classify_triangles (also the --stats categories).
ST_OUTSIDE = 0        # entirely outside one plane of the view volume
ST_DRAW = 1           # drawn as it is
ST_CLIP = 2           # crosses the near plane or the guard band: clipped, its pieces drawn
ST_BACK = 3           # back face, culled
ST_EDGE_ON = 4        # zero area on screen: seen edge-on, or collapsed by snapping to the sub-pixel grid
ST_NO_PIXEL = 5       # covers no pixel centre (its bounding box holds none)
N_STATUS = 6

MAX_POLY = 9          # a triangle clipped by 5 planes has at most 3 + 5 vertices (+1 slack)

# Work per part at least (polyshade.workers.parts_for): about 0.2 ms each.
MIN_VERTICES_PER_PART = 16384
MIN_FACES_PER_PART = 8192


def guard_factors(width, height):
    """(gx, gy): the guard band is |x| <= gx * w, |y| <= gy * w in clip space."""
    return 1.0 + 2.0 * GUARD_BAND_PX / width, 1.0 + 2.0 * GUARD_BAND_PX / height


def project_vertices(positions, view_projection, width, height, gx, gy, screen, fixed, outcode):
    """project_vertices_part() for every vertex, a range of vertices per current thread (polyshade.workers).

    positions (k, 3), screen (k, 4), fixed (k, 2): C-contiguous; the kernel gets them flat (views of
    the same memory, see project_vertices_part). Returns the union (bitwise or) of the outcodes:
    without OUT_NEAR or OUT_GUARD in it, no face of the frame needs clipping."""
    n_parts = parts_for(positions.shape[0], MIN_VERTICES_PER_PART)
    unions = np.zeros(n_parts, np.uint8)  # written once a part, at its end
    run_parts(project_vertices_part, n_parts, positions.reshape(-1), view_projection, width, height, gx, gy,
              screen.reshape(-1), fixed.reshape(-1), outcode, unions)
    return int(np.bitwise_or.reduce(unions))


@njit(cache=True, nogil=True, error_model="numpy")
def project_vertices_part(part, n_parts, positions, view_projection, width, height, gx, gy, screen, fixed, outcode,
                          unions):
    """Transform to clip space, divide by w, apply the viewport and snap, in one pass.

    This call does vertices [part * k // n_parts, (part + 1) * k // n_parts).

    positions: (3k,) float64 world space, vertex v at [3v, 3v + 3); view_projection: (4, 4)
    world-to-clip. Outputs, flat like positions: screen (4k,) [x_screen, y_screen (pixels, row 0 at
    the top), z_ndc, 1 / w]; fixed (2k,) int64 the screen position snapped to the sub-pixel grid;
    outcode (k,) uint8; unions[part] the union of this part's outcodes. Vertices in front of the
    near plane or outside the guard band get screen = 0 and fixed = 0 (never used: their triangles
    go to the clipper).

    Flat arrays, the matrix in scalars and no branch on the outcode: LLVM then knows each vertex's
    values lie a constant stride apart (a (k, 4) array's row length is a run-time value to it) and
    that no store changes the matrix, and it vectorises the loop, every vertex's 1 / w computed
    and then discarded where the outcode says so. ico8's 655,362 vertices, one thread: 7.1-7.4
    against 3.9-4.3 ms with (k, 4) arrays and a branch, the same bits.
    """
    k = outcode.shape[0]
    # This part's vertices as views indexed from 0: LLVM then knows no index is negative and drops
    # the negative-index fix-up of every load and store.
    first = part * k // n_parts
    end = (part + 1) * k // n_parts
    positions, screen = positions[3 * first:3 * end], screen[4 * first:4 * end]
    fixed, outcode = fixed[2 * first:2 * end], outcode[first:end]
    m = view_projection
    m00, m01, m02, m03 = m[0, 0], m[0, 1], m[0, 2], m[0, 3]
    m10, m11, m12, m13 = m[1, 0], m[1, 1], m[1, 2], m[1, 3]
    m20, m21, m22, m23 = m[2, 0], m[2, 1], m[2, 2], m[2, 3]
    m30, m31, m32, m33 = m[3, 0], m[3, 1], m[3, 2], m[3, 3]
    union = 0
    for v in range(outcode.shape[0]):
        px = positions[3 * v]
        py = positions[3 * v + 1]
        pz = positions[3 * v + 2]
        x = m00 * px + m01 * py + m02 * pz + m03
        y = m10 * px + m11 * py + m12 * pz + m13
        z = m20 * px + m21 * py + m22 * pz + m23
        w = m30 * px + m31 * py + m32 * pz + m33
        code = 0
        if z < -w or not w > 0.0:
            code |= OUT_NEAR
        if z > w:
            code |= OUT_FAR
        if x < -w:
            code |= OUT_LEFT
        if x > w:
            code |= OUT_RIGHT
        if y < -w:
            code |= OUT_BOTTOM
        if y > w:
            code |= OUT_TOP
        if x < -gx * w or x > gx * w or y < -gy * w or y > gy * w:
            code |= OUT_GUARD
        inv_w = 1.0 / w
        sx = (x * inv_w + 1.0) * 0.5 * width
        sy = (1.0 - y * inv_w) * 0.5 * height
        sz = z * inv_w
        if code & (OUT_NEAR | OUT_GUARD):
            sx = sy = sz = inv_w = 0.0
        screen[4 * v] = sx
        screen[4 * v + 1] = sy
        screen[4 * v + 2] = sz
        screen[4 * v + 3] = inv_w
        fixed[2 * v] = snap(sx)
        fixed[2 * v + 1] = snap(sy)
        outcode[v] = code
        union |= code
    unions[part] = union


@njit(cache=True)
def clip_position(positions, view_projection, v):
    """(x, y, z, w) in clip space of vertex v of positions (k, 3): the operations of
    project_vertices_part, in its order, so the same bits. The frame keeps no clip-space positions
    (32 bytes a vertex written every frame, and read only for the few faces the clipper handles):
    the clipper and facing_det compute them from the world-space ones."""
    m = view_projection
    px = positions[v, 0]
    py = positions[v, 1]
    pz = positions[v, 2]
    return (m[0, 0] * px + m[0, 1] * py + m[0, 2] * pz + m[0, 3],
            m[1, 0] * px + m[1, 1] * py + m[1, 2] * pz + m[1, 3],
            m[2, 0] * px + m[2, 1] * py + m[2, 2] * pz + m[2, 3],
            m[3, 0] * px + m[3, 1] * py + m[3, 2] * pz + m[3, 3])


@njit(cache=True)
def y_ranks(ya, yb, yc):
    """Each corner's place (0, 1, 2) in the stable sort of a triangle's corners by y (ties keep
    corner order), from comparisons alone: the draw list stores corner k at its place, without a
    branch. (int(): without JIT the comparisons are numpy bools, whose sum is their `or`.)"""
    return int(yb < ya) + int(yc < ya), int(ya <= yb) + int(yc < yb), int(ya <= yc) + int(yb <= yc)


@njit(cache=True)
def facing_det(positions, view_projection, a, b, c):
    """det[[x, y, w]] of three vertices in clip space (clip_position): > 0 front-facing
    (counter-clockwise in NDC).

    For a perspective projection this equals a positive multiple of dot(n, eye - v0) in eye space,
    so it is the exact facing test even for triangles that cross the eye's plane.
    """
    x0, y0, _, w0 = clip_position(positions, view_projection, a)
    x1, y1, _, w1 = clip_position(positions, view_projection, b)
    x2, y2, _, w2 = clip_position(positions, view_projection, c)
    return x0 * (y1 * w2 - w1 * y2) - y0 * (x1 * w2 - w1 * x2) + w0 * (x1 * y2 - y1 * x2)


# Rows of classify_triangles' per-chunk outputs: 8 values (one cache line) per chunk, so that chunks
# done by different threads never share a line.
COUNT_STRIDE = 8
# Its column of chunk_counts after the ST_* counts: how many of the chunk's ST_DRAW faces are back faces.
COUNT_DRAWN_BACK = N_STATUS
# Columns of its per-chunk extent of the faces to draw (in pixels).
EXTENT_AREA = 0       # summed screen area
EXTENT_COL0 = 1       # bounding box of the pixel centres they may cover: columns [col0, col1)
EXTENT_COL1 = 2
EXTENT_ROW0 = 3       # rows [row0, row1)
EXTENT_ROW1 = 4
EXTENT_DEPTH = 5      # summed z_ndc of their first corners (with the ST_DRAW count: the mean depth)
# Bins of rows of classify_triangles' raster work by rows (chunk_row_work), at most.
ROW_BINS = 64


def row_bin_shift(height):
    """The smallest s such that bins of 2**s rows cover `height` rows in at most ROW_BINS bins."""
    shift = 0
    while (height + (1 << shift) - 1) >> shift > ROW_BINS:
        shift += 1
    return shift


def classify_triangles(positions, view_projection, screen, fixed, outcode, triangles, cull_back, width, height,
                       n_chunks, status, facing, face_rows, chunk_counts, chunk_extent, setup_pixels, bin_shift,
                       chunk_row_work, draw_list=None, used_vertices=None):
    """classify_triangles_part() for every chunk, spread over the current threads (polyshade.workers).

    draw_list: None, or (draw_tris (m, 3) int32, draw_face (m,) int32, draw_facing (m,) int8,
    draw_rows (m, 2) int32) for a frame in which no face needs clipping (no vertex outcode has
    OUT_NEAR or OUT_GUARD: project_vertices says so): the drawn faces are then written to the draw
    list here, as build_draw_list would write them, instead of to status, facing and face_rows
    (left as they were), and the call returns (n_draw, n_back): the list is draw_*[:n_draw], n_back
    of its faces back-facing. used_vertices: with draw_list, None or (k,) uint8, already zeroed,
    set to 1 for every vertex a drawn face uses (build_draw_list's). Without draw_list, returns None.
    """
    n_parts = min(n_chunks, parts_for(triangles.shape[0], MIN_FACES_PER_PART))
    emit = draw_list is not None
    draw_tris, draw_face, draw_facing, draw_rows = draw_list if emit else _NO_DRAW_LIST
    used_vertices = _NO_VERTICES if used_vertices is None else used_vertices
    run_parts(classify_triangles_part, n_parts, positions, view_projection, screen, fixed, outcode, triangles,
              cull_back, width, height, n_chunks, status, facing, face_rows, chunk_counts, chunk_extent, setup_pixels,
              bin_shift, chunk_row_work, emit, draw_tris, draw_face, draw_facing, draw_rows, used_vertices)
    if not emit:
        return None
    # Part p wrote its faces from its first face on (part_draw_start); the parts after the first
    # move theirs down to follow the earlier parts' (a copy of the later parts' lists, far less
    # than build_draw_list's pass over every face).
    m = triangles.shape[0]
    drawn = chunk_counts[:, ST_DRAW]
    n_draw = 0
    for p in range(n_parts):
        chunks = slice(p * n_chunks // n_parts, (p + 1) * n_chunks // n_parts)
        start = part_draw_start(p, n_parts, n_chunks, m)
        count = int(drawn[chunks].sum())
        if start != n_draw and count:
            for array in (draw_tris, draw_face, draw_facing, draw_rows):
                array[n_draw:n_draw + count] = array[start:start + count]  # numpy copies overlapping ranges safely
        n_draw += count
    return n_draw, int(chunk_counts[:, COUNT_DRAWN_BACK].sum())


def part_draw_start(part, n_parts, n_chunks, m):
    """Where classify_triangles_part's part `part` writes its drawn faces in a draw list it emits:
    at its first chunk's first face (no part writes more entries than it has faces)."""
    return (part * n_chunks // n_parts) * m // n_chunks


# Placeholders for classify_triangles' draw-list arguments when it does not emit the list.
_NO_DRAW_LIST = (np.zeros((0, 3), np.int32), np.zeros(0, np.int32), np.zeros(0, np.int8), np.zeros((0, 2), np.int32))
_NO_VERTICES = np.zeros(0, np.uint8)


@njit(cache=True, nogil=True, error_model="numpy")
def classify_triangles_part(part, n_parts, positions, view_projection, screen, fixed, outcode, triangles, cull_back,
                            width, height, n_chunks, status, facing, face_rows, chunk_counts, chunk_extent,
                            setup_pixels, bin_shift, chunk_row_work, emit, draw_tris, draw_face, draw_facing, draw_rows,
                            used_vertices):
    """Decide per triangle: outside, back-face culled, edge-on, no pixel, drawn, or clipped.

    This call does chunks [part * n_chunks // n_parts, (part + 1) * n_chunks // n_parts);
    polyshade.workers.run_parts runs the parts.

    triangles: (m, 3) int32. cull_back: drop back faces. status: (m,) int8 output (ST_* codes).
    facing: (m,) int8 output, +1 front, -1 back (kept for two-sided lighting). face_rows: (m, 2) int32
    output, for ST_DRAW faces only, the rows [row0, row1) of the image their bounding box covers
    (the edge walker's bands skip a face outside theirs before fetching its corners). The faces are split
    into n_chunks contiguous chunks; chunk_counts: (n_chunks, COUNT_STRIDE) int64 output, row c
    holding how many faces of chunk c got each status (columns ST_*) and how many of its ST_DRAW
    faces are back-facing (column COUNT_DRAWN_BACK); chunk_extent: (n_chunks,
    COUNT_STRIDE) float64 output, the screen area, bounding box and summed depth (EXTENT_*) of its
    ST_DRAW faces, from which the pipeline estimates the overdraw, and whether the faces come
    nearer or farther along the draw order, before drawing (an empty box has col0 >= col1).
    chunk_row_work: (n_chunks, ROW_BINS) float64 output, the raster work of chunk c's ST_DRAW faces
    by rows of the image: bin k holds rows [k << bin_shift, (k + 1) << bin_shift) (bin_shift as
    row_bin_shift gives it), and a face adds its screen area plus setup_pixels, spread evenly over
    the bins its rows reach (from which the pipeline splits the rows between threads:
    bands.work_balanced_bounds); with 0 columns, not computed. A shift, not a division: two integer
    divisions a drawn face made the bunny's cull-and-clip stage 0.35 ms (30%) slower.
    positions: (k, 3) world space, view_projection (4, 4): facing_det's, for the faces the clipper
    will cut. screen: (k, 4) project_vertices' screen positions (column 2: z_ndc).

    Facing, as OpenGL decides it: for a triangle drawn as it is, from the signed area of its
    snapped screen corners (exact integers; clockwise in the y-down image = counter-clockwise in
    NDC = front), the same numbers the edge walker sets up with, so a triangle the snapping makes
    degenerate is edge-on here too. For a triangle the clipper will cut (a corner in front of the
    near plane or beyond the guard band, where there is no screen position), from the clip-space
    determinant (facing_det), exact even across the eye's plane.

    emit: write each ST_DRAW face to the draw list (draw_tris, draw_face, draw_facing, draw_rows,
    as build_draw_list_part writes it, from index part_draw_start(part, ...) on, in file order)
    and mark its vertices in used_vertices (when not 0-length), instead of writing status, facing
    and face_rows (untouched). Only for a frame in which no vertex is in front of the near plane or
    outside the guard band (no ST_CLIP face). That spares the frame build_draw_list's second pass
    over every face and its status: the cull-and-clip stage at 1080p, Gouraud, min / median of
    frames alternated in one process: ico8 on one thread 14.9 / 15.2 -> 12.9 / 13.2 ms, ico7 on
    two 2.14 / 2.35 -> 1.94 / 2.12 ms.
    """
    m = triangles.shape[0]
    with_row_work = chunk_row_work.shape[1] > 0
    mark = used_vertices.shape[0] > 0
    first_chunk = part * n_chunks // n_parts
    out_start = first_chunk * m // n_chunks  # part_draw_start
    out_tris, out_face = draw_tris[out_start:], draw_face[out_start:]
    out_facing, out_rows = draw_facing[out_start:], draw_rows[out_start:]
    slot = 0
    for chunk in range(first_chunk, (part + 1) * n_chunks // n_parts):
        for s in range(N_STATUS):
            chunk_counts[chunk, s] = 0
        n_back_drawn = 0
        area = 0.0
        depth_sum = 0.0
        box_col0 = width
        box_col1 = 0
        box_row0 = height
        box_row1 = 0
        # The chunk's faces as views indexed from 0 (see build_draw_list_part).
        first = chunk * m // n_chunks
        end = (chunk + 1) * m // n_chunks
        tris = triangles[first:end]
        rows = face_rows[first:end] if not emit else face_rows[0:0]
        chunk_status = status[first:end] if not emit else status[0:0]
        chunk_facing = facing[first:end] if not emit else facing[0:0]
        row_work = chunk_row_work[chunk]
        for k in range(row_work.shape[0]):
            row_work[k] = 0.0
        for f in range(end - first):
            # Unsigned corners: no wrap-around on the nine gathers through them (kernels/indexing.py).
            a = unsigned(tris[f, 0])
            b = unsigned(tris[f, 1])
            c = unsigned(tris[f, 2])
            face_facing = 1
            code_a = outcode[a]
            code_b = outcode[b]
            code_c = outcode[c]
            if code_a & code_b & code_c & OUT_VIEW:
                s = ST_OUTSIDE
            elif (code_a | code_b | code_c) & (OUT_NEAR | OUT_GUARD):
                det = facing_det(positions, view_projection, a, b, c)
                if det == 0.0 or not (det == det):
                    s = ST_EDGE_ON
                else:
                    if det < 0.0:
                        face_facing = -1
                    s = ST_BACK if det < 0.0 and cull_back else ST_CLIP
            else:
                xa = fixed[a, 0]
                xb = fixed[b, 0]
                xc = fixed[c, 0]
                ya = fixed[a, 1]
                yb = fixed[b, 1]
                yc = fixed[c, 1]
                area2 = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
                if area2 == 0:
                    s = ST_EDGE_ON
                elif area2 > 0 and cull_back:
                    face_facing = -1
                    s = ST_BACK
                else:
                    if area2 > 0:
                        face_facing = -1
                    # Reject a triangle whose bounding box holds no pixel centre inside the image.
                    col0 = max(ceil_div(min(xa, min(xb, xc)) - HALF, SUBPIXEL), 0)
                    col1 = min(ceil_div(max(xa, max(xb, xc)) - HALF, SUBPIXEL), width)
                    row0 = max(ceil_div(min(ya, min(yb, yc)) - HALF, SUBPIXEL), 0)
                    row1 = min(ceil_div(max(ya, max(yb, yc)) - HALF, SUBPIXEL), height)
                    if col0 >= col1 or row0 >= row1:
                        s = ST_NO_PIXEL
                    else:
                        s = ST_DRAW
                        if area2 > 0:
                            n_back_drawn += 1
                        if emit:
                            # build_draw_list_part's entry: the corners sorted by y, without a branch.
                            rank_a, rank_b, rank_c = y_ranks(ya, yb, yc)
                            out_tris[slot, rank_a] = a
                            out_tris[slot, rank_b] = b
                            out_tris[slot, rank_c] = c
                            out_face[slot] = first + f
                            out_facing[slot] = face_facing
                            out_rows[slot, 0] = row0
                            out_rows[slot, 1] = row1
                            slot += 1
                            if mark:
                                used_vertices[a] = 1
                                used_vertices[b] = 1
                                used_vertices[c] = 1
                        else:
                            rows[f, 0] = row0
                            rows[f, 1] = row1
                        area += abs(area2)
                        depth_sum += screen[a, 2]
                        if with_row_work:
                            bin0 = row0 >> bin_shift
                            bin1 = (row1 - 1) >> bin_shift
                            work = abs(area2) / (2.0 * SUBPIXEL * SUBPIXEL) + setup_pixels
                            if bin0 == bin1:
                                row_work[bin0] += work
                            else:
                                share = work / (bin1 - bin0 + 1)
                                for k in range(bin0, bin1 + 1):
                                    row_work[k] += share
                        box_col0 = min(box_col0, col0)
                        box_col1 = max(box_col1, col1)
                        box_row0 = min(box_row0, row0)
                        box_row1 = max(box_row1, row1)
            if not emit:
                chunk_status[f] = s
                chunk_facing[f] = face_facing
            chunk_counts[chunk, s] += 1
        chunk_counts[chunk, COUNT_DRAWN_BACK] = n_back_drawn
        chunk_extent[chunk, EXTENT_AREA] = area / (2.0 * SUBPIXEL * SUBPIXEL)
        chunk_extent[chunk, EXTENT_COL0] = box_col0
        chunk_extent[chunk, EXTENT_COL1] = box_col1
        chunk_extent[chunk, EXTENT_ROW0] = box_row0
        chunk_extent[chunk, EXTENT_ROW1] = box_row1
        chunk_extent[chunk, EXTENT_DEPTH] = depth_sum


@njit(cache=True)
def _plane_distance(p, plane, gx, gy):
    """Signed distance of clip-space point p (4,) to clip plane `plane` (>= 0 inside)."""
    if plane == 0:
        return p[2] + p[3]            # near: z >= -w
    elif plane == 1:
        return gx * p[3] + p[0]       # guard band left
    elif plane == 2:
        return gx * p[3] - p[0]       # guard band right
    elif plane == 3:
        return gy * p[3] + p[1]       # guard band bottom
    else:
        return gy * p[3] - p[1]       # guard band top


@njit(cache=True)
def _put_on_plane(p, plane, gx, gy):
    """Set the coordinate that the clip plane fixes to its exact value on the plane.

    An edge between two far-away vertices (a triangle spanning 1e25 around the view) meets a guard
    plane near the origin: p_src + t * (p_dst - p_src) then cancels catastrophically and the new
    vertex lands ~|p| * 2**-53 away from the plane, far outside the guard band. Along the plane's
    normal the exact value is known; the other coordinates keep errors relative to their own size.
    """
    if plane == 0:
        p[2] = -p[3]
    elif plane == 1:
        p[0] = -gx * p[3]
    elif plane == 2:
        p[0] = gx * p[3]
    elif plane == 3:
        p[1] = -gy * p[3]
    else:
        p[1] = gy * p[3]


@njit(cache=True)
def _clip_polygon(clip, a, b, c, gx, gy, poly, weights, tmp_poly, tmp_weights):
    """Sutherland-Hodgman clip of triangle (a, b, c) against the near plane and the guard band.

    poly: (MAX_POLY, 4) clip-space vertices out; weights: (MAX_POLY, 3) their clip-space
    barycentric weights on (a, b, c), so any per-vertex quantity can be interpolated afterwards.
    Returns the vertex count (0 when nothing is left). The intersection on an edge is always
    computed from its inside vertex, so two triangles sharing an edge get bit-identical points.
    """
    n = 3
    for i in range(4):
        poly[0, i] = clip[a, i]
        poly[1, i] = clip[b, i]
        poly[2, i] = clip[c, i]
    for i in range(3):
        for j in range(3):
            weights[i, j] = 1.0 if i == j else 0.0
    for plane in range(5):
        m = 0
        for i in range(n):
            j = (i + 1) % n
            di = _plane_distance(poly[i], plane, gx, gy)
            dj = _plane_distance(poly[j], plane, gx, gy)
            if di >= 0.0:
                tmp_poly[m, :] = poly[i, :]
                tmp_weights[m, :] = weights[i, :]
                m += 1
            if (di >= 0.0) != (dj >= 0.0):
                if di >= 0.0:
                    t = di / (di - dj)
                    src, dst = i, j
                else:
                    t = dj / (dj - di)
                    src, dst = j, i
                for q in range(4):
                    tmp_poly[m, q] = poly[src, q] + t * (poly[dst, q] - poly[src, q])
                _put_on_plane(tmp_poly[m], plane, gx, gy)
                for q in range(3):
                    tmp_weights[m, q] = weights[src, q] + t * (weights[dst, q] - weights[src, q])
                m += 1
        n = m
        for i in range(n):
            poly[i, :] = tmp_poly[i, :]
            weights[i, :] = tmp_weights[i, :]
        if n < 3:
            return 0
    return n


@njit(cache=True)
def _screen_weights(clip, a, b, c, p, fallback, out):
    """Weights on (a, b, c) that make a quantity affine in screen space across the original triangle.

    SPEC: with perspective_correct = false the values stay linear in screen space across the
    original triangle, also where clipping cut it. That is the affine function of NDC (x, y) that
    takes the vertices' values at their projections (a vertex behind the eye projects through the
    eye, as OpenGL's noperspective clipping does); out = barycentric coordinates of p's projection
    in the projected triangle. Falls back to `fallback` (the clip-space weights) where a vertex
    has w = 0 or the projected triangle is degenerate.
    """
    wa = clip[a, 3]
    wb = clip[b, 3]
    wc = clip[c, 3]
    if wa == 0.0 or wb == 0.0 or wc == 0.0 or p[3] == 0.0:
        out[:] = fallback
        return
    xa, ya = clip[a, 0] / wa, clip[a, 1] / wa
    xb, yb = clip[b, 0] / wb, clip[b, 1] / wb
    xc, yc = clip[c, 0] / wc, clip[c, 1] / wc
    xp, yp = p[0] / p[3], p[1] / p[3]
    area = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
    if area == 0.0 or not (area == area):
        out[:] = fallback
        return
    lb = ((xp - xa) * (yc - ya) - (xc - xa) * (yp - ya)) / area
    lc = ((xb - xa) * (yp - ya) - (xp - xa) * (yb - ya)) / area
    out[0] = 1.0 - lb - lc
    out[1] = lb
    out[2] = lc


@njit(cache=True)
def clip_triangles(positions, view_projection, triangles, faces, perspective, width, height, gx, gy,
                   extra_screen, extra_fixed, extra_weights, extra_source, piece_count, pieces):
    """Clip the triangles `faces` (indices into `triangles`) and emit their pieces.

    positions: (k, 3) world space, view_projection (4, 4): the faces' corners in clip space
    (clip_position).

    For each clipped face i: piece_count[i] pieces, written as rows pieces[offset:offset+count]
    of local polygon vertex numbers turned into extra-vertex indices (relative to the extra arrays).
    extra_screen (E, 4): [x_screen, y_screen, z_ndc, 1/w] of each new vertex, extra_fixed (E, 2) its
    snapped screen position; extra_weights (E, 3):
    weights on the source triangle's vertices for interpolating per-vertex quantities
    (clip-space weights when perspective, screen-space affine weights otherwise);
    extra_source (E,): the source face. Capacities: E >= MAX_POLY * len(faces),
    pieces >= (MAX_POLY - 2) * len(faces). Returns (n_extra_vertices, n_pieces).
    """
    poly = np.empty((MAX_POLY, 4))
    weights = np.empty((MAX_POLY, 3))
    tmp_poly = np.empty((MAX_POLY, 4))
    tmp_weights = np.empty((MAX_POLY, 3))
    screen_w = np.empty(3)
    corners = np.empty((3, 4))  # the face's corners in clip space
    n_extra = 0
    n_pieces = 0
    for i in range(faces.shape[0]):
        f = faces[i]
        for corner in range(3):
            corners[corner, 0], corners[corner, 1], corners[corner, 2], corners[corner, 3] = clip_position(
                positions, view_projection, triangles[f, corner])
        n = _clip_polygon(corners, 0, 1, 2, gx, gy, poly, weights, tmp_poly, tmp_weights)
        piece_count[i] = max(n - 2, 0)
        first = n_extra
        for v in range(n):
            w = poly[v, 3]
            inv_w = 1.0 / w
            extra_screen[n_extra, 0] = (poly[v, 0] * inv_w + 1.0) * 0.5 * width
            extra_screen[n_extra, 1] = (1.0 - poly[v, 1] * inv_w) * 0.5 * height
            extra_screen[n_extra, 2] = poly[v, 2] * inv_w
            extra_screen[n_extra, 3] = inv_w
            # The clipped polygon lies within the guard band; clamping to it only guards the
            # fixed-point arithmetic against a vertex that rounding left slightly outside.
            extra_screen[n_extra, 0] = min(max(extra_screen[n_extra, 0], -GUARD_BAND_PX), width + GUARD_BAND_PX)
            extra_screen[n_extra, 1] = min(max(extra_screen[n_extra, 1], -GUARD_BAND_PX), height + GUARD_BAND_PX)
            extra_fixed[n_extra, 0] = snap(extra_screen[n_extra, 0])
            extra_fixed[n_extra, 1] = snap(extra_screen[n_extra, 1])
            if perspective:
                extra_weights[n_extra, :] = weights[v, :]
            else:
                _screen_weights(corners, 0, 1, 2, poly[v], weights[v], screen_w)
                extra_weights[n_extra, :] = screen_w
            extra_source[n_extra] = f
            n_extra += 1
        for v in range(1, n - 1):
            pieces[n_pieces, 0] = first
            pieces[n_pieces, 1] = first + v
            pieces[n_pieces, 2] = first + v + 1
            n_pieces += 1
    return n_extra, n_pieces


def build_draw_list(triangles, fixed, status, facing, face_rows, height, piece_count, pieces, n_mesh_vertices,
                    chunk_counts, draw_tris, draw_face, draw_facing, draw_rows, used_vertices):
    """Write the draw list in file order: each drawn face once, each clipped face as its pieces.

    A drawn face's corners are written sorted by their snapped y (fixed, project_vertices'), ties in
    corner order: the order the edge walker sorts them into, so that its sorting network finds them
    sorted and its branches are always predicted (their outcome is otherwise a coin toss per face).
    ico7 Gouraud at 1080p, one thread: raster 16.4-17.1 -> 15.6-16.1 ms. The winding is then lost
    from draw_tris (facing keeps it; draw_face gives the face's own corners).

    piece_count / pieces: clip_triangles' output for the clipped faces in file order (their pieces
    are consecutive rows of `pieces`). Piece vertex indices are shifted by n_mesh_vertices so that
    draw_tris indexes [mesh vertices | extra vertices]. chunk_counts: classify_triangles' per-chunk
    status counts, from which each chunk's place in the list is known beforehand, so that the
    chunks are written in parallel (build_draw_list_part) into the same list for any thread count.
    draw_tris (T, 3), draw_face (T,), draw_facing (T,), draw_rows (T, 2): outputs, T = drawn
    faces + pieces; draw_rows is a row range [first, end) the triangle stays within:
    classify_triangles' face_rows for a drawn face, the whole image [0, height) for a piece.
    used_vertices: (k,) uint8, set to 1 for every mesh vertex a drawn or clipped face uses (what
    per-vertex lighting must cover), or a 0-length array to skip that. Returns how many draw
    triangles are back faces.
    """
    n_chunks = chunk_counts.shape[0]
    clips = chunk_counts[:, ST_CLIP]
    clip_start = np.zeros(n_chunks + 1, np.int64)
    np.cumsum(clips, out=clip_start[1:])
    piece_end = np.zeros(piece_count.shape[0] + 1, np.int64)
    np.cumsum(piece_count, out=piece_end[1:])
    chunk_piece = piece_end[clip_start]  # first piece row of each chunk's first clipped face
    slot_start = np.zeros(n_chunks + 1, np.int64)
    np.cumsum(chunk_counts[:, ST_DRAW] + np.diff(chunk_piece), out=slot_start[1:])
    if used_vertices.shape[0] > 0:
        used_vertices.fill(0)
    chunk_back = np.zeros(n_chunks, np.int64)
    run_parts(build_draw_list_part, min(n_chunks, parts_for(triangles.shape[0], MIN_FACES_PER_PART)), n_chunks,
              slot_start, clip_start, chunk_piece, triangles, fixed, status, facing, face_rows, height, piece_count,
              pieces, n_mesh_vertices, draw_tris, draw_face, draw_facing, draw_rows, used_vertices, chunk_back)
    return int(chunk_back.sum())


@njit(cache=True, nogil=True, error_model="numpy")
def build_draw_list_part(part, n_parts, n_chunks, slot_start, clip_start, chunk_piece, triangles, fixed, status,
                         facing, face_rows, height, piece_count, pieces, n_mesh_vertices, draw_tris, draw_face,
                         draw_facing, draw_rows, used_vertices, chunk_back):
    """build_draw_list's chunks [part * n_chunks // n_parts, (part + 1) * n_chunks // n_parts), the
    faces split into chunks as classify_triangles_part splits them. Chunk c writes the list from
    slot_start[c], its clipped faces are clip_start[c], ... of piece_count, their pieces start at
    row chunk_piece[c] of `pieces`; chunk_back[c] gets its back-facing count. Chunks that share a
    vertex both store 1 into used_vertices (already zeroed): the same byte, the same value."""
    mark = used_vertices.shape[0] > 0
    m = triangles.shape[0]
    for chunk in range(part * n_chunks // n_parts, (part + 1) * n_chunks // n_parts):
        # The chunk's part of every array as a view indexed from 0: LLVM then knows each index is
        # not negative and drops the negative-index fix-up of every load and store (with the
        # chunk's face range as loop bounds instead: 2.8-2.9 against 2.2 ms for ico8's 1.3M faces
        # on one thread).
        first = chunk * m // n_chunks
        end = (chunk + 1) * m // n_chunks
        tris, rows = triangles[first:end], face_rows[first:end]
        stat, face_facing = status[first:end], facing[first:end]
        out_tris = draw_tris[slot_start[chunk]:]
        out_face = draw_face[slot_start[chunk]:]
        out_facing = draw_facing[slot_start[chunk]:]
        out_rows = draw_rows[slot_start[chunk]:]
        counts = piece_count[clip_start[chunk]:]
        chunk_pieces = pieces[chunk_piece[chunk]:]
        slot = 0
        clipped = 0
        piece = 0
        n_back = 0
        for i in range(stat.shape[0]):
            s = stat[i]
            if s == ST_DRAW:
                a = unsigned(tris[i, 0])
                b = unsigned(tris[i, 1])
                c = unsigned(tris[i, 2])
                ya = fixed[a, 1]
                yb = fixed[b, 1]
                yc = fixed[c, 1]
                # Each corner stored at its place in the stable sort by y: no branch to mispredict.
                rank_a, rank_b, rank_c = y_ranks(ya, yb, yc)
                out_tris[slot, rank_a] = a
                out_tris[slot, rank_b] = b
                out_tris[slot, rank_c] = c
                out_face[slot] = first + i
                out_facing[slot] = face_facing[i]
                out_rows[slot, 0] = rows[i, 0]
                out_rows[slot, 1] = rows[i, 1]
                slot += 1
                if face_facing[i] < 0:
                    n_back += 1
            elif s == ST_CLIP:
                for p in range(piece, piece + counts[clipped]):
                    out_tris[slot, 0] = chunk_pieces[p, 0] + n_mesh_vertices
                    out_tris[slot, 1] = chunk_pieces[p, 1] + n_mesh_vertices
                    out_tris[slot, 2] = chunk_pieces[p, 2] + n_mesh_vertices
                    out_face[slot] = first + i
                    out_facing[slot] = face_facing[i]
                    out_rows[slot, 0] = 0
                    out_rows[slot, 1] = height
                    slot += 1
                    if face_facing[i] < 0:
                        n_back += 1
                piece += counts[clipped]
                clipped += 1
            else:
                continue
            if mark:
                used_vertices[unsigned(tris[i, 0])] = 1
                used_vertices[unsigned(tris[i, 1])] = 1
                used_vertices[unsigned(tris[i, 2])] = 1
        chunk_back[chunk] = n_back


@njit(cache=True)
def interpolate_extra(channels, triangles, extra_source, extra_weights, out):
    """Per-vertex channels of the clipper's new vertices: out[e] = sum_i weights[e, i] * channels[tri[i]].

    Serial: the clipper makes few vertices (a handful per triangle crossing the near plane).
    """
    n_channels = channels.shape[1]
    for e in range(extra_source.shape[0]):
        f = extra_source[e]
        for ch in range(n_channels):
            out[e, ch] = (extra_weights[e, 0] * channels[triangles[f, 0], ch]
                          + extra_weights[e, 1] * channels[triangles[f, 1], ch]
                          + extra_weights[e, 2] * channels[triangles[f, 2], ch])
