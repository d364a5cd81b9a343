"""Reading OBJ files into Mesh arrays, vectorised with numpy (no Python loop over lines).

What is read (``polyshade.mesh`` says why OBJ is not read through trimesh):

- A UTF-8 byte-order mark at the start is skipped. Line ends are LF, CRLF or a lone CR. A
  backslash right before a line end joins the next line to this one (the backslash and the line
  end become one blank).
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

Plain files (``v`` and ``vn`` lines of three numbers, corners ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn``
of positive indices: what most exporters write) are read in one compiled pass over the bytes instead
(``_scan_plain``, kernels/objtext.py), which gives up on anything else and leaves it to the code
below; both give the same arrays, bit for bit.

How: the file is one uint8 array. Its lines are classified by their first bytes and the payloads
of each kind gathered with one byte mask into one text per kind (the payloads joined by newlines),
so no Python object is made per line; numbers are parsed by ``np.fromstring`` (C speed, correctly
rounded floats). Since the face indices only mean something together with the count of
``v``/``vn`` lines before each face line, the kind of every geometry line is kept in file order.
The common cases have shortcuts, each checked for and otherwise left to the general code (which
also names what is wrong with a malformed file): text already single-spaced, v lines of three
numbers, faces all written one way (``1 2 3``, ``1//1 2//2 3//3``: the corners are strided views
of the numbers), positive indices (no per-corner count of the lines before each face), each
position with one normal (no sort to split vertices by normal). Arrays the size of the file are
uint8 or bool; int64 ones have one entry per line, token or corner.
"""

from __future__ import annotations

import re

import numpy as np

from polyshade.errors import MeshError
from polyshade.textnumbers import parse_numbers

_V, _VN, _F = 0, 1, 2
_NEWLINE, _SPACE, _TAB, _HASH, _SLASH = ord("\n"), ord(" "), ord("\t"), ord("#"), ord("/")
_RUNS_OF_BLANKS = re.compile(rb"[ \t\f\v]+")
_BLANKS_AROUND_NEWLINE = re.compile(rb" ?\n ?")
_NOT_BLANK = re.compile(rb"[^ \t]")
_BLANK_STEPS = 8
# The UTF-8 byte-order mark some Windows editors write at the start of a text file.
_UTF8_BOM = b"\xef\xbb\xbf"


def read_obj(data: bytes, path: str) -> dict:
    """Parse OBJ bytes into from_arrays keyword arguments (vertices, triangles, file_normals, vertex_colors)."""
    from polyshade.mesh import fan_triangulate, polygon_histogram

    if data.startswith(_UTF8_BOM):
        data = data[len(_UTF8_BOM):]  # (before the first keyword, it would hide that line)
    plain = _scan_plain(data)
    if plain is not None:
        positions, normals, corner_v, corner_vn, counts = plain
        colors = kind = None  # (kind: only relative indices need it, and a plain file has none)
    else:
        kind, texts, line_counts = _geometry_lines(_normalize_line_ends(data))
        if len(kind) == 0:
            raise MeshError(f"{path}: no vertices or faces found; is this an OBJ file?")
        if line_counts[_F] == 0:
            raise MeshError(f"{path}: the file has no faces (f lines)")
        positions, colors = _obj_vertices(texts[_V], line_counts[_V], path)
        normals = _obj_normals(texts[_VN], line_counts[_VN], path)
        corner_v, corner_vn, counts = _obj_faces(texts[_F], line_counts[_F], path)

    v_index = _resolve_obj_indices(corner_v, kind, counts, None, _V, len(positions), "vertex", path)
    has_vn = None if corner_vn is None else corner_vn != 0
    sizes = polygon_histogram(counts)
    if has_vn is None or not has_vn.any():
        return dict(vertices=positions, triangles=fan_triangulate(v_index, counts),
                    file_normals=None, vertex_colors=colors, polygon_sizes=sizes)

    vn_index = np.full(len(corner_vn), -1, dtype=np.int64)
    vn_index[has_vn] = _resolve_obj_indices(corner_vn[has_vn], kind, counts, has_vn, _VN, len(normals), "normal",
                                            path)
    corner_vertex, first_corner = _split_by_normal(v_index, vn_index, len(positions), len(normals))
    vertex_normals = np.full((len(first_corner), 3), np.nan)
    with_normal = vn_index[first_corner] >= 0
    vertex_normals[with_normal] = normals[vn_index[first_corner][with_normal]]
    return dict(vertices=positions[v_index[first_corner]],
                triangles=fan_triangulate(corner_vertex, counts),
                file_normals=vertex_normals,
                vertex_colors=None if colors is None else colors[v_index[first_corner]],
                polygon_sizes=sizes)


def _scan_plain(data: bytes):
    """(positions, normals, corner_v, corner_vn | None, counts) of a plain file (kernels/objtext.py:
    v and vn lines of three numbers, corners v, v/vt, v//vn or v/vt/vn of positive indices), as
    the general code below reads them, in one compiled pass over the bytes; None for any other file.

    The general code makes about ten passes over the file and its numbers: a 1.3M-face OBJ of
    55 MB took 0.73 s, 0.2 s of it in np.fromstring; one of the same with vt and vn 2.4 s.
    """
    if b"\r" in data or b"\\" in data:
        return None  # line ends and continuations to normalise first
    from polyshade.kernels.objtext import OUT_OF_ROOM, count_lines, scan_plain_obj
    from polyshade.precompile import ensure_compiled

    ensure_compiled()  # the first kernel a render of an OBJ file needs: on a cold cache, compile them all
    chars = np.frombuffer(data, dtype=np.uint8)
    n_lines = int(count_lines(chars)) + 1
    # Room for every line being a vertex, a normal or a face, and for three corners a line (a
    # triangle mesh has at most that, a quad mesh too: it has about as many vertices as faces);
    # more, when that runs out, for a corner every two bytes ("1 ").
    vertices = np.empty((n_lines, 3))
    normals = np.empty((n_lines, 3))
    counts = np.empty(n_lines, np.int32)
    room = 3 * n_lines
    while True:
        corners = np.empty(room, np.int32)
        corner_normals = np.empty(room, np.int32)
        n_vertices, n_normals, n_faces, n_corners, any_normal = scan_plain_obj(chars, vertices, normals, corners,
                                                                               corner_normals, counts)
        if n_vertices != OUT_OF_ROOM or room > len(data) // 2:
            break
        room = len(data) // 2 + 1
    if n_vertices <= 0 or n_faces <= 0:
        return None  # not plain, or no vertices or faces (the general code says which)
    corner_vn = corner_normals[:n_corners].astype(np.int64) if any_normal else None
    return (vertices[:n_vertices], normals[:n_normals], corners[:n_corners].astype(np.int64), corner_vn,
            counts[:n_faces].astype(np.int64))


def _split_by_normal(v_index, vn_index, n_positions, n_normals) -> tuple[np.ndarray, np.ndarray]:
    """One vertex per distinct (v, vn) pair, in order of first use: a position with several normals
    (a crease, a flat-shaded cube) is split, as the file intends.

    v_index, vn_index: per corner, 0-based (vn -1 where the corner has none). Returns the vertex of
    each corner and the first corner of each vertex.
    """
    corners = len(v_index)
    # Usually a position has the same normal (or none) wherever it is used, "1//1 2//2 3//3": then
    # the pairs are the positions used, and their first uses are found without sorting the corners.
    normal_of = np.full(n_positions, -2, dtype=np.int64)
    normal_of[v_index] = vn_index
    if np.array_equal(normal_of[v_index], vn_index):
        first_use = np.full(n_positions, corners, dtype=np.int64)
        np.minimum.at(first_use, v_index, np.arange(corners))
        first_corner = np.sort(first_use[first_use < corners])
        vertex_of_position = np.empty(n_positions, dtype=np.int64)
        vertex_of_position[v_index[first_corner]] = np.arange(len(first_corner))
        return vertex_of_position[v_index], first_corner
    key = v_index * (n_normals + 1) + (vn_index + 1)
    _, first_use, inverse = np.unique(key, return_index=True, return_inverse=True)
    order = np.argsort(first_use, kind="stable")
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    return rank[inverse.reshape(-1)], first_use[order]


# ---- lines


def _normalize_line_ends(data: bytes) -> bytes:
    """LF line ends, continuations joined, and a final LF (so that every line ends in one)."""
    # Each replace copies the whole file; the searches that skip them are several times cheaper.
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    if b"\\" in data:
        data = data.replace(b"\\\n", b" ")
    if not data.endswith(b"\n"):
        data += b"\n"
    return data


def _is_blank(chars: np.ndarray) -> np.ndarray:
    return (chars == _SPACE) | (chars == _TAB)


def _skip_blanks(data: bytes, chars: np.ndarray, at: np.ndarray) -> None:
    """Advance each position of ``at`` (in place) past spaces and tabs; every line ends in a newline,
    so no position runs past its line.

    Usually no position is on a blank, or all are on one (the blank after the keyword): a few
    vectorised steps, each moving the positions still on a blank by one. Longer runs (deep
    indentation, padding) then take one C-level search each rather than a numpy step per blank.
    """
    moving = np.flatnonzero(_is_blank(chars[at]))
    for _ in range(_BLANK_STEPS):
        if len(moving) == 0:
            return
        at[moving] += 1
        moving = moving[_is_blank(chars[at[moving]])]
    for i in moving.tolist():
        at[i] = _NOT_BLANK.search(data, int(at[i])).start()


def _geometry_lines(data: bytes) -> tuple[np.ndarray, list[bytes], list[int]]:
    """The kind (_V, _VN, _F) of every geometry line in file order, and per kind its payloads joined by newlines.

    data: LF line ends and a final LF (_normalize_line_ends). Returns (kind int8 array, [text per
    kind], [lines per kind]).
    """
    chars = np.frombuffer(data, dtype=np.uint8)
    line_end = np.flatnonzero(chars == _NEWLINE)
    keyword = np.empty_like(line_end)
    keyword[0] = 0
    keyword[1:] = line_end[:-1] + 1
    _skip_blanks(data, chars, keyword)  # indented lines are rare but allowed
    first = chars[keyword]
    candidate = (first == ord("v")) | (first == ord("f"))
    if not candidate.all():  # (the subsets are copies: skip them for files of v and f lines only)
        keyword, first, line_end = keyword[candidate], first[candidate], line_end[candidate]
    # Every keyword now starts with 'v' or 'f', not with its line's newline, so keyword + 1 (and
    # keyword + 2 after a 'vn', keyword + 2 or 3 after the keyword's blank) is still on its line.
    second = chars[keyword + 1]
    kind = np.full(len(keyword), -1, dtype=np.int8)
    kind[(first == ord("f")) & _is_blank(second)] = _F
    is_v = first == ord("v")
    kind[is_v & _is_blank(second)] = _V
    maybe_vn = np.flatnonzero(is_v & (second == ord("n")))
    kind[maybe_vn[_is_blank(chars[keyword[maybe_vn] + 2])]] = _VN
    start = keyword + 2
    start[kind == _VN] += 1
    geometry = kind >= 0
    if not geometry.all():
        kind, start, line_end = kind[geometry], start[geometry], line_end[geometry]
    _skip_blanks(data, chars, start)
    end = line_end  # exclusive; the byte there (newline or '#') becomes the separator
    if b"#" in data:
        hashes = np.flatnonzero(chars == _HASH)
        following = np.searchsorted(hashes, start)
        hash_at = hashes[np.minimum(following, len(hashes) - 1)]
        end = np.where((following < len(hashes)) & (hash_at < line_end), hash_at, line_end)

    texts, line_counts = [], []
    for which in (_V, _VN, _F):
        lines = np.flatnonzero(kind == which)
        line_counts.append(len(lines))
        cut = None if end is line_end else end[lines] != line_end[lines]
        texts.append(_gather_lines(chars, start[lines], end[lines], cut))
    return kind, texts, line_counts


def _gather_lines(chars, start, end, cut) -> bytes:
    """chars[start[i]:end[i]] for all i, joined by newlines; ``cut``: where chars[end] is not a newline (or None)."""
    if len(start) == 0:
        return b""
    # Each line's bytes and the byte at its end, selected by a mask built from run lengths (no
    # index array per byte). The mask only spans this kind's lines: in the usual file, all v lines
    # then all f lines, each kind costs a pass over its own part of the file only.
    span_start = start[0]
    lengths = np.empty(2 * len(start), dtype=np.int64)
    lengths[0] = 0
    lengths[2::2] = start[1:] - end[:-1] - 1
    lengths[1::2] = end - start + 1
    selected = np.zeros(len(lengths), dtype=bool)
    selected[1::2] = True
    text = chars[span_start:end[-1] + 1][np.repeat(selected, lengths)]
    if cut is not None and cut.any():
        text[(np.cumsum(lengths[1::2]) - 1)[cut]] = _NEWLINE
    return text[:-1].tobytes()


# ---- numbers


def _normalize_blanks(text: bytes) -> bytes:
    """Single spaces between the tokens of each line and none at line ends."""
    if not any(blank in text for blank in (b"\t", b"\f", b"\v")):  # memchr: fast
        # Most writers separate tokens with single spaces already. Then no separator (space or
        # newline) follows another, which one vectorised pass confirms: several times cheaper
        # than searching for "  ", " \n" and "\n " (a "\n\n", an empty line, takes the slow path).
        chars = np.frombuffer(text, dtype=np.uint8)
        separator = (chars == _SPACE) | (chars == _NEWLINE)
        if not (separator[1:] & separator[:-1]).any():
            return text.strip(b" ")
    # The regular expressions cost seconds on a 70 MB file: only run where they change something.
    if any(blank in text for blank in (b"  ", b"\t", b"\f", b"\v")):
        text = _RUNS_OF_BLANKS.sub(b" ", text)
    if b" \n" in text or b"\n " in text:
        text = _BLANKS_AROUND_NEWLINE.sub(b"\n", text)
    return text.strip(b" ")


def _tokens_per_line(text: bytes, n_lines: int) -> np.ndarray:
    """Token count of each of the n_lines lines of a _normalize_blanks text."""
    if n_lines == 0:
        return np.zeros(0, dtype=np.int64)
    chars = np.frombuffer(text, dtype=np.uint8)
    separator = (chars == _SPACE) | (chars == _NEWLINE)
    if len(chars) and chars[0] != _NEWLINE and chars[-1] != _NEWLINE and not (separator[1:] & separator[:-1]).any():
        # No empty line (in a normalised text only an empty line puts two separators in a row), so
        # a line's tokens are the separators from the one after the previous newline to its own.
        separators = chars[separator]
        newline = np.flatnonzero(separators == _NEWLINE)
        return np.diff(newline, prepend=-1, append=len(separators))
    newline = np.flatnonzero(chars == _NEWLINE)
    line_end = np.append(newline, len(chars))
    line_start = np.insert(newline + 1, 0, 0)
    # Spaces per line from the sorted space positions (a running count over every character
    # would be an int64 array 8 times the file's size).
    spaces = np.flatnonzero(chars == _SPACE)
    count = np.searchsorted(spaces, line_end) - np.searchsorted(spaces, line_start) + 1
    count[line_end == line_start] = 0
    return count


def _numbers(text: bytes, dtype, expected: int) -> np.ndarray | None:
    """All whitespace-separated numbers of text, or None unless there are exactly ``expected``."""
    if expected == 0:
        return np.zeros(0, dtype)
    values = parse_numbers(text, dtype)
    return values if values is not None and len(values) == expected else None


def _parse_numbers(text: bytes, dtype, expected: int, what: str, path: str) -> np.ndarray:
    """_numbers, or MeshError naming ``what``."""
    values = _numbers(text, dtype, expected)
    if values is None:
        raise MeshError(f"{path}: malformed {what}: not all values are numbers")
    return values


# ---- the three kinds of lines


def _obj_vertices(text, n_lines, path) -> tuple[np.ndarray, np.ndarray | None]:
    """Positions (n,3) and colours (n,3) | None of the v lines (their payloads joined by newlines):
    x y z [w] or x y z r g b [a]."""
    if n_lines == 0:
        raise MeshError(f"{path}: the file has faces but no vertices (v lines)")
    text = _normalize_blanks(text)
    counts = _tokens_per_line(text, n_lines)
    values = _parse_numbers(text, np.float64, int(counts.sum()), "vertex (v) line", path)
    if np.all(counts == 3):
        return values.reshape(-1, 3), None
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


def _obj_normals(text, n_lines, path) -> np.ndarray:
    """The vn lines (their payloads joined by newlines) as (k,3) float64 (not normalised)."""
    if n_lines == 0:
        return np.zeros((0, 3))
    text = _normalize_blanks(text)
    counts = _tokens_per_line(text, n_lines)
    if np.any(counts != 3):
        raise MeshError(f"{path}: normal (vn) {int(np.flatnonzero(counts != 3)[0]) + 1} does not have 3 numbers")
    return _parse_numbers(text, np.float64, 3 * n_lines, "normal (vn) line", path).reshape(-1, 3)


def _obj_faces(text, n_lines, path) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Raw (1-based or negative) v index per corner, vn index per corner (0 = absent) or None when no
    corner has one, and corners per face, of the f lines (their payloads joined by newlines)."""
    text = _normalize_blanks(text)
    return _regular_faces(text, n_lines) or _any_faces(text, n_lines, path)


def _regular_faces(text, n_lines) -> tuple[np.ndarray, np.ndarray | None, np.ndarray] | None:
    """_obj_faces of faces that all have the first one's layout (all "1 2 3", all "1//1 2//2 3//3",
    ...), or None.

    Most files are written so. Then the corners are strided views of the numbers, empty fields need
    not be filled in, and the per-token bookkeeping of _any_faces is not needed. None also for
    anything malformed: _any_faces names the problem.
    """
    chars = np.frombuffer(text, dtype=np.uint8)
    if len(chars) == 0:
        return None
    blank_or_newline = (chars == _SPACE) | (chars == _NEWLINE)
    has_slash = b"/" in text
    separator = blank_or_newline | (chars == _SLASH) if has_slash else blank_or_newline
    # Tokens are never empty, except fields after a '/' ("1//3", "1/2/"): a separator at either
    # end, or after a blank or newline, is malformed (an empty vertex reference).
    if separator[0] or separator[-1] or (blank_or_newline[:-1] & separator[1:]).any():
        return None
    after = np.append(chars[separator], _NEWLINE)  # the separator after each token
    fields = 1 + int(np.argmax(after != _SLASH))  # of the first corner
    face_tokens = 1 + int(np.argmax(after == _NEWLINE))  # of the first face
    corners = face_tokens // fields
    if fields > 3 or face_tokens % fields or corners < 3 or len(after) != n_lines * face_tokens:
        return None
    layout = np.array(([_SLASH] * (fields - 1) + [_SPACE]) * corners, dtype=np.uint8)
    layout[-1] = _NEWLINE
    if not (after.reshape(n_lines, face_tokens) == layout).all():
        return None
    numbers_per_corner, vn_column = 1, None
    if has_slash:
        # Which fields are empty (the vt of "1//3"), from the byte after each '/': the same in
        # every corner, or this is not one layout.
        empty = separator[1:][chars[:-1] == _SLASH].reshape(-1, fields - 1)
        if not (empty == empty[0]).all():
            return None
        numbers_per_corner = fields - int(empty[0].sum())
        if fields == 3 and not empty[0, 1]:
            vn_column = numbers_per_corner - 1
        text = text.replace(b"/", b" ")
    numbers = _numbers(text, np.int64, n_lines * corners * numbers_per_corner)
    if numbers is None:
        return None
    corner_v = numbers[::numbers_per_corner]
    if not corner_v.all():  # an index 0
        return None
    corner_vn = None if vn_column is None else numbers[vn_column::numbers_per_corner]
    return corner_v, corner_vn, np.full(n_lines, corners, dtype=np.int64)


def _fill_empty_fields(text: bytes) -> bytes:
    """"1//3" -> "1/0/3", "1/" -> "1/0": a 0 after every '/' followed by a separator or the end."""
    chars = np.frombuffer(text, dtype=np.uint8)
    slash = np.flatnonzero(chars == _SLASH)
    following = chars[np.minimum(slash + 1, len(chars) - 1)]
    empty = (slash == len(chars) - 1) | (following == _SLASH) | (following == _SPACE) | (following == _NEWLINE)
    if not empty.any():
        return text
    return np.insert(chars, slash[empty] + 1, ord("0")).tobytes()


def _any_faces(text, n_lines, path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """_obj_faces of any normalised f text, or the MeshError that names what is wrong with it."""
    if b"/" in text:
        # Make empty fields explicit ("1//3" -> "1/0/3"): 0 is never a valid OBJ index, so it can
        # stand for "absent" once every corner has its fields in place.
        text = _fill_empty_fields(text)
    chars = np.frombuffer(text, dtype=np.uint8)
    separator_mask = (chars == _SPACE) | (chars == _SLASH) | (chars == _NEWLINE)
    # An empty reference (two separators in a row, or one at either end) cannot be read.
    adjacent = separator_mask[1:] & separator_mask[:-1]
    if len(chars) == 0 or separator_mask[0] or separator_mask[-1] or adjacent.any():
        where = int(np.argmax(adjacent)) if adjacent.any() else 0
        face = 1 + int(np.count_nonzero(chars[:where] == _NEWLINE))
        raise MeshError(f"{path}: malformed face (f line) near face {face}: an empty vertex reference")
    separators = chars[separator_mask]
    n_tokens = len(separators) + 1
    numbers = _parse_numbers(text.replace(b"/", b" "), np.int64, n_tokens, "face (f) line", path)
    # What follows each token decides its role: '/' = the next token is the next field of the same
    # corner, ' ' = the next token starts a corner, '\n' = the next token starts a face.
    after = np.append(separators, _NEWLINE)
    starts_corner = np.ones(n_tokens, dtype=bool)
    starts_corner[1:] = after[:-1] != _SLASH
    starts_face = np.ones(n_tokens, dtype=bool)
    starts_face[1:] = after[:-1] == _NEWLINE
    corner_token = np.flatnonzero(starts_corner)
    fields = np.diff(np.append(corner_token, n_tokens))
    if np.any(fields > 3):
        raise MeshError(f"{path}: malformed face (f line): a vertex reference has more than v/vt/vn")
    face_of_corner = np.cumsum(starts_face[corner_token]) - 1
    counts = np.bincount(face_of_corner, minlength=n_lines)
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


# ---- indices


def _resolve_obj_indices(raw, kind, counts, corners, which, total, what, path) -> np.ndarray:
    """0-based indices from OBJ's 1-based (positive) or relative (negative) ones, range-checked.

    raw: per corner (of all corners, or of those where ``corners`` is True), into the lines of kind
    ``which`` (_V or _VN); kind: per geometry line; counts: corners per face.
    """
    if raw.min() > 0:
        index = raw - 1
        if index.max() < total:
            # The usual file: no relative index and none out of range, so the per-corner arrays
            # below (two int64 arrays the size of the corners) are not needed.
            return index
    # Relative indices count back from the lines of that kind read before each face line.
    face_of_corner = np.repeat(np.arange(len(counts)), counts)
    if corners is not None:
        face_of_corner = face_of_corner[corners]
    defined_before = np.cumsum(kind == which)[kind == _F][face_of_corner]
    index = np.where(raw > 0, raw - 1, defined_before + raw)
    bad = (index < 0) | (index >= total)
    if np.any(bad):
        corner = int(np.flatnonzero(bad)[0])
        raise MeshError(f"{path}: face {int(face_of_corner[corner]) + 1} refers to {what} {int(raw[corner])}, "
                        f"which does not exist ({int(defined_before[corner])} defined before that face, "
                        f"{total} in the file)")
    return index
