"""Reading OBJ files into Mesh arrays with numpy alone, vectorised (no Python loop per face).

What is read (``polyshade.mesh`` says why OBJ is not read through trimesh):

- Line ends are LF, CRLF or a lone CR. A backslash right before a line end joins the next line
  to this one (the backslash and the line end become one blank).
- Geometry lines are ``v``, ``vn`` and ``f``: the keyword, possibly after spaces or tabs, then at
  least one space or tab (``v\\t1 2 3`` is a vertex). Their payload ends at the line end or at a
  ``#``. Every other line (``vt``, ``o``, ``g``, ``s``, ``usemtl``, ``mtllib``, comments, unknown
  keywords like the stray ``$`` in cow.obj) is skipped: materials, textures (doorman.obj's missing
  PNGs, capsule.mtl's ``Tr``), ``vt``, groups and objects do not affect the geometry; objects and
  groups are concatenated in file order.
- ``v x y z [w]`` or ``v x y z r g b [a]``; the colours are kept when every v line has them,
  divided by 255 when they are within 0..255 but not within [0, 1].
- ``vn x y z``, not normalised.
- ``f`` corners ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn``, at least 3 per face. Indices are
  1-based, or negative: relative to the ``v`` (``vn``) lines read before that face line, so that
  several objects can each use -1, -2, ... The index 0 is an error.
- When corners name normals, a vertex is made per distinct (v, vn) pair, in order of first use
  (a position with several normals, a crease, is split as the file intends); corners without a vn
  get NaN normals.

Since the face indices only mean something together with the count of ``v``/``vn`` lines before
each face line, the ``v``/``vn`` lines are parsed by the same code as the ``f`` lines.
"""

from __future__ import annotations

import re
import warnings

import numpy as np

from polyshade.errors import MeshError

# One regex pass over the file classifies the lines that carry geometry; everything else (vt, o,
# g, s, usemtl, mtllib, comments, unknown keywords like the stray "$" in cow.obj) is skipped. The
# payload stops at a '#' comment.
_OBJ_GEOMETRY_LINE = re.compile(rb"^[ \t]*(v|vn|f)[ \t]+([^\n#]*)", re.MULTILINE)
_OBJ_KIND = {b"v": 0, b"vn": 1, b"f": 2}
_RUNS_OF_BLANKS = re.compile(rb"[ \t\f\v]+")
_BLANKS_AROUND_NEWLINE = re.compile(rb" ?\n ?")
_EMPTY_INDEX_FIELD = re.compile(rb"/(?=[/ \n]|\Z)")


def _join_lines(payloads) -> bytes:
    """Join payloads one per line, with single spaces between the tokens and none at line ends."""
    text = b"\n".join(payloads)
    # The regular expressions cost seconds on a 70 MB file; most writers separate tokens with
    # single spaces already, which a few substring searches (fast, C-level) can confirm.
    if any(blank in text for blank in (b"  ", b"\t", b"\f", b"\v")):
        text = _RUNS_OF_BLANKS.sub(b" ", text)
    if b" \n" in text or b"\n " in text:
        text = _BLANKS_AROUND_NEWLINE.sub(b"\n", text)
    return text.strip(b" ")


def _tokens_per_line(text: bytes, n_lines: int) -> np.ndarray:
    """Token count of each of the n_lines lines of a _join_lines text."""
    if n_lines == 0:
        return np.zeros(0, dtype=np.int64)
    chars = np.frombuffer(text, dtype=np.uint8)
    newline = np.flatnonzero(chars == ord("\n"))
    line_end = np.append(newline, len(chars))
    line_start = np.insert(newline + 1, 0, 0)
    # Spaces per line from the sorted space positions (a running count over every character
    # would be an int64 array 8 times the file's size).
    spaces = np.flatnonzero(chars == ord(" "))
    count = np.searchsorted(spaces, line_end) - np.searchsorted(spaces, line_start) + 1
    count[line_end == line_start] = 0
    return count


def _parse_numbers(text: bytes, dtype, expected: int, what: str, path: str) -> np.ndarray:
    """All whitespace-separated numbers of text; MeshError unless there are exactly ``expected``."""
    with warnings.catch_warnings():
        # numpy warns (DeprecationWarning) and returns a partial result at the first bad token
        warnings.simplefilter("error")
        try:
            values = np.fromstring(text, dtype=dtype, sep=" ") if expected else np.zeros(0, dtype)
        except (ValueError, DeprecationWarning):
            values = None
    if values is None or len(values) != expected:
        raise MeshError(f"{path}: malformed {what}: not all values are numbers")
    return values


def read_obj(data: bytes, path: str) -> dict:
    """Parse OBJ bytes into from_arrays keyword arguments (vertices, triangles, file_normals, vertex_colors)."""
    from polyshade.mesh import fan_triangulate, polygon_histogram

    data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n").replace(b"\\\n", b" ")
    lines = _OBJ_GEOMETRY_LINE.findall(data)
    if not lines:
        raise MeshError(f"{path}: no vertices or faces found; is this an OBJ file?")
    # Plain lists and an int8 code per line: numpy object arrays of two million byte strings
    # cost more than the parsing itself.
    kind = np.fromiter((_OBJ_KIND[keyword] for keyword, _ in lines), np.int8, len(lines))
    is_v, is_vn, is_f = kind == 0, kind == 1, kind == 2
    if not is_f.any():
        raise MeshError(f"{path}: the file has no faces (f lines)")
    payloads = ([], [], [])
    for keyword, payload in lines:
        payloads[_OBJ_KIND[keyword]].append(payload)

    positions, colors = _obj_vertices(payloads[0], path)
    normals = _obj_normals(payloads[1], path)
    # Relative indices count back from the v / vn lines read before each face line.
    v_before = np.cumsum(is_v)[is_f]
    vn_before = np.cumsum(is_vn)[is_f]
    corner_v, corner_vn, counts = _obj_faces(payloads[2], path)
    face_of_corner = np.repeat(np.arange(len(counts)), counts)

    v_index = _resolve_obj_indices(corner_v, v_before[face_of_corner], len(positions), face_of_corner,
                                   "vertex", path)
    has_vn = corner_vn != 0
    sizes = polygon_histogram(counts)
    if not has_vn.any():
        return dict(vertices=positions, triangles=fan_triangulate(v_index, counts),
                    file_normals=None, vertex_colors=colors, polygon_sizes=sizes)

    vn_index = np.full(len(corner_vn), -1, dtype=np.int64)
    vn_index[has_vn] = _resolve_obj_indices(corner_vn[has_vn], vn_before[face_of_corner[has_vn]], len(normals),
                                            face_of_corner[has_vn], "normal", path)
    # One vertex per distinct (v, vn) pair, in order of first use: a position with several
    # normals (a crease, a flat-shaded cube) is split, as the file intends.
    key = v_index * (len(normals) + 1) + (vn_index + 1)
    _, first_use, inverse = np.unique(key, return_index=True, return_inverse=True)
    order = np.argsort(first_use, kind="stable")
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    corner_vertex = rank[inverse.reshape(-1)]
    first_corner = first_use[order]
    vertex_normals = np.full((len(order), 3), np.nan)
    with_normal = vn_index[first_corner] >= 0
    vertex_normals[with_normal] = normals[vn_index[first_corner][with_normal]]
    return dict(vertices=positions[v_index[first_corner]],
                triangles=fan_triangulate(corner_vertex, counts),
                file_normals=vertex_normals,
                vertex_colors=None if colors is None else colors[v_index[first_corner]],
                polygon_sizes=sizes)


def _obj_vertices(payloads, path) -> tuple[np.ndarray, np.ndarray | None]:
    """Positions (n,3) and colours (n,3) | None of the v lines: x y z [w] or x y z r g b [a]."""
    if len(payloads) == 0:
        raise MeshError(f"{path}: the file has faces but no vertices (v lines)")
    text = _join_lines(payloads)
    counts = _tokens_per_line(text, len(payloads))
    values = _parse_numbers(text, np.float64, int(counts.sum()), "vertex (v) line", path)
    bad = ~np.isin(counts, (3, 4, 6, 7))
    if bad.any():
        raise MeshError(f"{path}: vertex {int(np.flatnonzero(bad)[0]) + 1} has {int(counts[bad][0])} numbers; "
                        f"expected x y z [w] or x y z r g b")
    start = np.zeros(len(counts), dtype=np.int64)
    np.cumsum(counts[:-1], out=start[1:])
    positions = values[start[:, None] + np.arange(3)]
    colors = None
    if np.all(counts >= 6):
        colors = values[start[:, None] + np.arange(3, 6)]
        # Most writers use [0,1]; some write 0..255 (the format has no rule): take the range the
        # values show rather than clamp the whole mesh to white.
        if colors.size and colors.max() > 1.0 and colors.max() <= 255.0 and colors.min() >= 0.0:
            colors = colors / 255.0
        if not np.all(np.isfinite(colors) & (colors >= 0.0) & (colors <= 1.0)):
            raise MeshError(f"{path}: vertex colours (v x y z r g b) are not within [0, 1] (or 0..255)")
    return positions, colors


def _obj_normals(payloads, path) -> np.ndarray:
    """The vn lines as (k,3) float64 (not normalised)."""
    if len(payloads) == 0:
        return np.zeros((0, 3))
    text = _join_lines(payloads)
    counts = _tokens_per_line(text, len(payloads))
    if np.any(counts != 3):
        raise MeshError(f"{path}: normal (vn) {int(np.flatnonzero(counts != 3)[0]) + 1} does not have 3 numbers")
    return _parse_numbers(text, np.float64, 3 * len(payloads), "normal (vn) line", path).reshape(-1, 3)


def _obj_faces(payloads, path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Raw (1-based or negative, 0 = absent) v and vn index per corner, and corners per face."""
    # Make empty fields explicit ("1//3" -> "1/0/3"): 0 is never a valid OBJ index, so it can
    # stand for "absent" once every corner has its fields in place.
    text = _join_lines(payloads)
    if b"/" in text:
        text = _EMPTY_INDEX_FIELD.sub(b"/0", text)
    chars = np.frombuffer(text, dtype=np.uint8)
    separator_mask = (chars == ord(" ")) | (chars == ord("/")) | (chars == ord("\n"))
    separators = chars[separator_mask]
    separator_at = np.flatnonzero(separator_mask)
    # An empty reference (two separators in a row, or one at either end) cannot be read.
    adjacent = np.flatnonzero(np.diff(separator_at) == 1)
    if len(chars) == 0 or separator_mask[0] or separator_mask[-1] or len(adjacent):
        where = separator_at[adjacent[0]] if len(adjacent) else 0
        face = 1 + int(np.count_nonzero(chars[:where] == ord("\n")))
        raise MeshError(f"{path}: malformed face (f line) near face {face}: an empty vertex reference")
    n_tokens = len(separators) + 1
    numbers = _parse_numbers(text.replace(b"/", b" "), np.int64, n_tokens, "face (f) line", path)
    # What follows each token decides its role: '/' = the next token is the next field of the same
    # corner, ' ' = the next token starts a corner, '\n' = the next token starts a face.
    after = np.append(separators, ord("\n"))
    starts_corner = np.ones(n_tokens, dtype=bool)
    starts_corner[1:] = after[:-1] != ord("/")
    starts_face = np.ones(n_tokens, dtype=bool)
    starts_face[1:] = after[:-1] == ord("\n")
    corner_token = np.flatnonzero(starts_corner)
    fields = np.diff(np.append(corner_token, n_tokens))
    if np.any(fields > 3):
        raise MeshError(f"{path}: malformed face (f line): a vertex reference has more than v/vt/vn")
    face_of_corner = np.cumsum(starts_face[corner_token]) - 1
    counts = np.bincount(face_of_corner, minlength=len(payloads))
    if np.any(counts < 3):
        face = int(np.flatnonzero(counts < 3)[0])
        raise MeshError(f"{path}: face {face + 1} (f line) has {int(counts[face])} vertices; a face needs at least 3")
    corner_v = numbers[corner_token]
    corner_vn = np.where(fields == 3, numbers[np.minimum(corner_token + 2, n_tokens - 1)], 0)
    # "1/0" style vt-only references made a 0 in the vt field; that is fine, vt is not used.
    if np.any(corner_v == 0):
        face = int(face_of_corner[np.flatnonzero(corner_v == 0)[0]])
        raise MeshError(f"{path}: face {face + 1} (f line) has vertex index 0 (OBJ indices start at 1)")
    return corner_v, corner_vn, counts


def _resolve_obj_indices(raw, defined_before, total, face_of_corner, what, path) -> np.ndarray:
    """0-based indices from OBJ's 1-based (positive) or relative (negative) ones, range-checked."""
    index = np.where(raw > 0, raw - 1, defined_before + raw)
    bad = (index < 0) | (index >= total)
    if np.any(bad):
        corner = int(np.flatnonzero(bad)[0])
        raise MeshError(f"{path}: face {int(face_of_corner[corner]) + 1} refers to {what} {int(raw[corner])}, "
                        f"which does not exist ({int(defined_before[corner])} defined before that face, "
                        f"{total} in the file)")
    return index
