"""One pass over the bytes of a plain OBJ file: its v and vn lines' numbers and its f lines' indices.

Plain means what many writers produce (np.savetxt, Blender's and MeshLab's exporters; 6 of the 8
OBJ files of ../shared/meshes): ``v x y z`` and ``vn x y z`` with three decimal numbers, ``f``
corners ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn`` of positive indices, any other line skipped.
polyshade.obj reads every other file (and finds what is wrong with a malformed one) with its
vectorised numpy code; this kernel only recognises the plain case and gives up on anything else,
so the two always give the same arrays.

A number is read exactly when its significant digits are at most 15 and its decimal exponent within
+-22 (Clinger's fast path: the digits are an exact float64, so is the power of ten, and one
multiplication or division rounds once, to the float64 nearest to the decimal, as strtod gives);
any other number makes the file not plain here.
"""
import numpy as np

from .jit import njit

_NEWLINE = 10
_SPACE = 32
_TAB = 9
_HASH = 35
_SLASH = 47
_DOT = 46
_MINUS = 45
_PLUS = 43
_ZERO = 48
_NINE = 57

# Exact float64 powers of ten, 10**0 .. 10**22 (10**22 is the largest one a float64 holds exactly).
_POWERS_OF_TEN = np.array([float(10 ** k) for k in range(23)])
MAX_DIGITS = 15
MAX_EXPONENT = 22
# An index or exponent this large is not read (an index must fit the int32 corners; an exponent
# beyond MAX_EXPONENT is off the fast path anyway).
TOO_LARGE = 10 ** 9
# scan_plain_obj's result when `corners` is too short for the file's corners.
OUT_OF_ROOM = -2


@njit(cache=True, nogil=True, _nrt=False)
def _digits(chars, i):
    """(value, count, position after them) of the decimal digits at chars[i]; the value stops
    growing once it reaches TOO_LARGE (leading zeros do not count towards that)."""
    n = chars.shape[0]
    value = 0
    count = 0
    while i < n and _ZERO <= chars[i] <= _NINE:
        if value < TOO_LARGE:
            value = value * 10 + (int(chars[i]) - _ZERO)
        count += 1
        i += 1
    return value, count, i


@njit(cache=True, _nrt=False)
def _decimal(chars, i, powers):
    """(value, position after it, ok) of the decimal number at chars[i] (the fast path above)."""
    n = chars.shape[0]
    negative = False
    if i < n and (chars[i] == _MINUS or chars[i] == _PLUS):
        negative = chars[i] == _MINUS
        i += 1
    mantissa = 0
    digits = 0          # significant digits in the mantissa
    exponent = 0        # of ten, applied to the mantissa
    seen_digit = False
    after_point = False
    while i < n:  # digits, at most one '.' among them
        c = chars[i]
        if _ZERO <= c <= _NINE:
            seen_digit = True
            d = int(c) - _ZERO
            if mantissa != 0 or d != 0:
                if digits == MAX_DIGITS:
                    return 0.0, i, False
                mantissa = mantissa * 10 + d
                digits += 1
            if after_point:
                exponent -= 1
        elif c == _DOT and not after_point:
            after_point = True
        else:
            break
        i += 1
    if not seen_digit:
        return 0.0, i, False
    if i < n and (chars[i] == 101 or chars[i] == 69):  # e, E
        i += 1
        exponent_negative = False
        if i < n and (chars[i] == _MINUS or chars[i] == _PLUS):
            exponent_negative = chars[i] == _MINUS
            i += 1
        written, exponent_digits, i = _digits(chars, i)
        if exponent_digits == 0:
            return 0.0, i, False
        exponent += -written if exponent_negative else written
    if not (i >= n or chars[i] == _SPACE or chars[i] == _TAB or chars[i] == _NEWLINE or chars[i] == _HASH):
        return 0.0, i, False
    if mantissa == 0:
        value = 0.0
    elif exponent > MAX_EXPONENT or exponent < -MAX_EXPONENT:
        return 0.0, i, False
    elif exponent >= 0:
        value = float(mantissa) * powers[exponent]
    else:
        value = float(mantissa) / powers[-exponent]
    return (-value if negative else value), i, True


@njit(cache=True, nogil=True)
def count_lines(chars):
    """The number of LF bytes in chars (uint8): for a 143 MB file 38 ms, where bytes.count took 73."""
    lines = 0
    for i in range(chars.shape[0]):
        lines += chars[i] == _NEWLINE
    return lines


@njit(cache=True, nogil=True, _nrt=False)
def _numbers3(chars, i, out, row, powers):
    """Three numbers of a v or vn line from chars[i] into out[row]; (position after the line's
    payload, ok): ok when exactly three numbers on the fast path end at the line end or a '#'."""
    n = chars.shape[0]
    for k in range(3):
        while i < n and (chars[i] == _SPACE or chars[i] == _TAB):
            i += 1
        value, i, ok = _decimal(chars, i, powers)
        if not ok:
            return i, False
        out[row, k] = value
    while i < n and (chars[i] == _SPACE or chars[i] == _TAB):
        i += 1
    return i, i >= n or chars[i] == _NEWLINE or chars[i] == _HASH


@njit(cache=True, nogil=True, _nrt=False)
def _index(chars, i):
    """(the positive integer at chars[i], position after it); 0 when there is none (or it is 0, or
    TOO_LARGE or more: not plain)."""
    value, digits, i = _digits(chars, i)
    if digits == 0 or value >= TOO_LARGE:
        return 0, i
    return value, i


@njit(cache=True, nogil=True)
def scan_plain_obj(chars, vertices, normals, corners, corner_normals, counts):
    """Read the plain OBJ text `chars` (uint8, LF line ends: no CR, no backslash continuations).

    Outputs: vertices (n_lines, 3) and normals (n_lines, 3) float64, the v and vn lines in order;
    corners int32, every f line's vertex indices one after the other, as written (1-based), and
    corner_normals int32 beside them, each corner's vn index (0 where it has none); counts
    (n_lines,) int32, the corners of each f line. Returns (vertices, normals, faces, corners read,
    whether any corner names a normal); (OUT_OF_ROOM, ...) when `corners` is too short; (-1, ...)
    when the text is not plain (a corner other than v, v/vt, v//vn or v/vt/vn of positive
    indices, a v or vn line without exactly three numbers, a face of fewer than three corners, a
    number off the fast path, an index beyond the vertices or normals), which the caller then reads
    with the general code.
    """
    n = chars.shape[0]
    powers = _POWERS_OF_TEN
    n_vertices = 0
    n_normals = 0
    n_faces = 0
    n_corners = 0
    largest = 0
    largest_normal = 0
    i = 0
    while i < n:
        while i < n and (chars[i] == _SPACE or chars[i] == _TAB):
            i += 1
        if i >= n:
            break
        c = chars[i]
        keyword = 0  # 1: v, 2: f, 3: vn, 0: any other line
        if c == 118 and i + 1 < n:  # v
            after = chars[i + 1]
            if after == _SPACE or after == _TAB:
                keyword = 1
            elif after == 110 and i + 2 < n and (chars[i + 2] == _SPACE or chars[i + 2] == _TAB):  # vn
                keyword = 3
        elif c == 102 and i + 1 < n and (chars[i + 1] == _SPACE or chars[i + 1] == _TAB):  # f
            keyword = 2
        if keyword == 1:
            i, ok = _numbers3(chars, i + 2, vertices, n_vertices, powers)
            if not ok:
                return -1, -1, -1, -1, False  # a fourth number (w, a colour) or something else
            n_vertices += 1
        elif keyword == 3:
            i, ok = _numbers3(chars, i + 3, normals, n_normals, powers)
            if not ok:
                return -1, -1, -1, -1, False
            n_normals += 1
        elif keyword == 2:
            i += 2
            m = 0
            while True:
                while i < n and (chars[i] == _SPACE or chars[i] == _TAB):
                    i += 1
                if i >= n or chars[i] == _NEWLINE or chars[i] == _HASH:
                    break
                index, i = _index(chars, i)
                normal = 0
                if index == 0:
                    return -1, -1, -1, -1, False  # a sign, a zero, a huge index, or no number
                if i < n and chars[i] == _SLASH:  # v/vt, v//vn or v/vt/vn
                    i += 1
                    if i < n and chars[i] != _SLASH:
                        texture, i = _index(chars, i)  # read to check its form, not kept
                        if texture == 0:
                            return -1, -1, -1, -1, False
                    if i < n and chars[i] == _SLASH:
                        normal, i = _index(chars, i + 1)
                        if normal == 0:
                            return -1, -1, -1, -1, False
                ends = i >= n or chars[i] == _SPACE or chars[i] == _TAB or chars[i] == _NEWLINE or chars[i] == _HASH
                if not ends:
                    return -1, -1, -1, -1, False
                if n_corners == corners.shape[0]:
                    return OUT_OF_ROOM, -1, -1, -1, False
                corners[n_corners] = index
                corner_normals[n_corners] = normal
                n_corners += 1
                largest = max(largest, index)
                largest_normal = max(largest_normal, normal)
                m += 1
            if m < 3:
                return -1, -1, -1, -1, False
            counts[n_faces] = m
            n_faces += 1
        # The rest of the line (a comment after the payload, or a line of another kind).
        while i < n and chars[i] != _NEWLINE:
            i += 1
        i += 1
    if largest > n_vertices or largest_normal > n_normals:
        return -1, -1, -1, -1, False
    return n_vertices, n_normals, n_faces, n_corners, largest_normal > 0
