"""Reading PLY files (ascii, binary little and big endian) with numpy alone, vectorised.

Two layers:

- :func:`read_elements` knows the format: the header, the three encodings, every element and
  property, lists included. Each element comes back as a :class:`PlyElement` whose columns have
  the types the header declares.
- :func:`read_ply` takes from them what a Mesh needs (see its docstring) and is what
  ``polyshade.mesh.load_mesh`` calls.

How the body is decoded: an element's rows are read with one numpy structured dtype over the bytes
(``np.frombuffer``, no per-row Python). For an element with list properties the dtype has to
assume the lengths of the lists; we take those of the element's first row, then check every row's
own counts against them. When all agree (the common case: a mesh of triangles) the element is one
array. Where a row disagrees, the rows before it were read right; decoding resumes there with that
row's lengths. So an element is read as "runs" of consecutive rows with equal list lengths, one
numpy step per run: fast for meshes of triangles, of quads, or of long stretches of either, slow
(about 5 microseconds a run) for files whose polygon sizes change at nearly every row.

ASCII is decoded by the same code: the whole body is parsed into float64 numbers at once, and those
numbers are read as a "binary" body in which every value, list count included, is one float64
cell. Values are then checked and cast to their declared types (an integer property must hold an
integer within its type's range; float32 values are rounded from the float64 parse, as in C).

Not supported: PLY versions other than 1.0, header lines ending in a lone ``\\r`` (old Mac OS),
and, in ascii, anything after the last element's values (binary files may have trailing bytes).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from polyshade.errors import MeshError
from polyshade.textnumbers import parse_numbers

# The PLY type names and their aliases -> numpy types (without byte order).
_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_BYTE_ORDERS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_ASCII_CELL = np.dtype(np.float64)
# After a run of equal-length rows ends, the next attempt reads at most this many rows, or twice
# the length of the run just read: a file that changes polygon size often is not scanned to its
# end at every change, and long runs still cost one numpy step each.
_MIN_WINDOW = 64


# --------------------------------------------------------------------------------------------------
# The header


@dataclass(frozen=True)
class PlyProperty:
    """One property of an element: ``dtype`` is its value type (native byte order); for a list,
    ``count_dtype`` is the type of the count that precedes its items, otherwise None."""

    name: str
    dtype: np.dtype
    count_dtype: np.dtype | None = None

    @property
    def is_list(self) -> bool:
        return self.count_dtype is not None

    @property
    def count_field(self) -> str:
        """The field name of a list's count in the row dtype; cannot clash (a space is not allowed
        in a PLY name, which the header separates by whitespace)."""
        return f"{self.name} count"


@dataclass(frozen=True)
class _Element:
    name: str
    count: int
    properties: tuple[PlyProperty, ...]


@dataclass(frozen=True)
class _Header:
    byte_order: str | None  # "<" or ">" for binary; None for ascii
    elements: tuple[_Element, ...]
    body_start: int  # offset of the first byte after the end_header line


class _BadHeaderLine(Exception):
    """A header line that cannot be read; the message says why, the caller adds where."""


def _malformed(path: str, detail: str) -> MeshError:
    return MeshError(f"{path}: malformed or truncated PLY ({detail})")


def _read_header(data: bytes, path: str) -> _Header:
    """The header's format, elements and properties, and where the body starts; MeshError if malformed."""
    if not data.startswith(b"ply"):
        raise MeshError(f"{path}: not a PLY file (it does not start with 'ply')")
    encoding = None
    elements = []  # [name, count, [properties]] while they are being declared
    for number, words, next_line in _header_lines(data, path):
        keyword = words[0] if words else ""
        try:
            if number == 1:
                if words != ["ply"]:
                    raise MeshError(f"{path}: not a PLY file (its first line is not 'ply')")
            elif keyword in ("", "comment", "obj_info"):
                continue
            elif keyword == "format":
                if encoding is not None:
                    raise _BadHeaderLine("a second format line")
                encoding = _format(words)
            elif keyword == "element":
                elements.append(_element_start(words, [name for name, _, _ in elements]))
            elif keyword == "property":
                if not elements:
                    raise _BadHeaderLine("a property before any element line")
                elements[-1][2].append(_property(words, [prop.name for prop in elements[-1][2]]))
            elif words == ["end_header"]:
                if encoding is None:
                    raise _BadHeaderLine("end_header before any format line")
                return _Header(_BYTE_ORDERS[encoding], tuple(_Element(name, count, tuple(properties))
                                                             for name, count, properties in elements), next_line)
            else:
                raise _BadHeaderLine(f"{_shown(words)} is not a header line "
                                     f"(format, element, property, comment, obj_info or end_header)")
        except _BadHeaderLine as exc:
            raise _malformed(path, f"header line {number}: {exc}") from None


def _header_lines(data: bytes, path: str):
    """Yield (line number from 1, whitespace-separated words, offset of the next line) per header line.

    Lines end in \\n or \\r\\n. Lines are decoded one at a time so that a file without end_header
    fails at its first line of binary data rather than after scanning all of it.
    """
    start = 0
    for number in itertools.count(1):
        end = data.find(b"\n", start)
        if end < 0:
            raise _malformed(path, "the header has no end_header line")
        try:
            text = data[start:end].decode("ascii")
        except UnicodeDecodeError:
            raise _malformed(path, f"header line {number} is not ASCII text; is end_header missing?") from None
        start = end + 1
        yield number, text.split(), start


def _shown(words) -> str:
    """A header line for a message, shortened: it may be binary data read as text."""
    text = " ".join(words)
    return repr(text if len(text) <= 40 else text[:40] + "...")


def _format(words) -> str:
    """The encoding (a key of _BYTE_ORDERS) of a ``format ENCODING 1.0`` line."""
    if len(words) != 3:
        raise _BadHeaderLine(f"{_shown(words)} is not 'format ENCODING 1.0'")
    if words[1] not in _BYTE_ORDERS:
        raise _BadHeaderLine(f"unknown format {words[1]!r} (ascii, binary_little_endian or binary_big_endian)")
    if words[2] != "1.0":
        raise _BadHeaderLine(f"unsupported PLY version {words[2]!r} (only 1.0 is defined)")
    return words[1]


def _element_start(words, declared_names) -> list:
    """[name, count, []] of an ``element NAME COUNT`` line."""
    if len(words) != 3:
        raise _BadHeaderLine(f"{_shown(words)} is not 'element NAME COUNT'")
    name, count = words[1], words[2]
    if not count.isdigit():
        raise _BadHeaderLine(f"the count of element {name!r} is {count!r}, not a non-negative integer")
    if name in declared_names:
        raise _BadHeaderLine(f"element {name!r} is declared twice")
    return [name, int(count), []]


def _property(words, declared_names) -> PlyProperty:
    """The property of a ``property TYPE NAME`` or ``property list COUNTTYPE ITEMTYPE NAME`` line."""
    if len(words) == 3 and words[1] != "list":
        prop = PlyProperty(words[2], _type(words[1]))
    elif len(words) == 5 and words[1] == "list":
        count_dtype = _type(words[2])
        if count_dtype.kind not in "iu":
            raise _BadHeaderLine(f"the count type of list {words[4]!r} is {words[2]!r}, not an integer type")
        prop = PlyProperty(words[4], _type(words[3]), count_dtype)
    else:
        raise _BadHeaderLine(f"{_shown(words)} is not 'property TYPE NAME' or "
                             f"'property list COUNTTYPE ITEMTYPE NAME'")
    if prop.name in declared_names:
        raise _BadHeaderLine(f"property {prop.name!r} is declared twice in its element")
    return prop


def _type(name: str) -> np.dtype:
    if name not in _TYPES:
        raise _BadHeaderLine(f"unknown property type {name!r}")
    return np.dtype(_TYPES[name])


# --------------------------------------------------------------------------------------------------
# The body


class PlyElement:
    """The decoded rows of one element, as ``runs``: consecutive rows in structured arrays, each
    array's rows having the same list lengths (one run when all rows do).

    Columns come out in the types the header declares (binary: in the file's byte order).
    """

    def __init__(self, name: str, count: int, properties, runs, from_text: bool, path: str):
        self.name = name
        self.count = count
        self.properties = {prop.name: prop for prop in properties}
        self.runs = runs
        self._from_text = from_text  # ascii: the runs hold float64 numbers, checked and cast on the way out
        self._path = path

    def __repr__(self):
        return f"PlyElement({self.name!r}, {self.count} rows, {len(self.runs)} runs)"

    def values(self, name: str) -> np.ndarray:
        """(count,) values of a scalar property."""
        prop = self.properties[name]
        return self._declared(_joined([run[name] for run in self.runs], np.zeros(0, prop.dtype)), prop)

    def lists(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(the items of all rows one after the other, (count,) int64 lengths) of a list property."""
        prop = self.properties[name]
        items = _joined([run[name].reshape(-1) for run in self.runs], np.zeros(0, prop.dtype))
        lengths = np.repeat(np.array([run.dtype[name].shape[0] for run in self.runs], dtype=np.int64),
                            [len(run) for run in self.runs])
        return self._declared(items, prop), lengths

    def _declared(self, values: np.ndarray, prop: PlyProperty) -> np.ndarray:
        """Values as the property's type: ascii float64 numbers checked (integers) and cast."""
        if not self._from_text:
            return values
        if prop.dtype.kind in "iu":
            limits = np.iinfo(prop.dtype)
            fits = (values >= limits.min) & (values <= limits.max) & (values == np.trunc(values))  # False for NaN
            if not fits.all():
                bad = values[~fits][0]
                raise _malformed(self._path, f"element {self.name!r}: {prop.name} value {bad:g} is not an "
                                             f"integer within {prop.dtype}'s range {limits.min}..{limits.max}")
        with np.errstate(over="ignore"):  # 1e300 as float32 is inf, which the Mesh rejects by name
            return values.astype(prop.dtype)


def _joined(arrays, empty: np.ndarray) -> np.ndarray:
    """The arrays one after the other: the only one itself (no copy), ``empty`` when there are none."""
    if not arrays:
        return empty
    return arrays[0] if len(arrays) == 1 else np.concatenate(arrays)


def read_elements(data: bytes, path: str) -> list[PlyElement]:
    """Every element of a PLY file, decoded, in file order; MeshError naming ``path`` if malformed."""
    header = _read_header(data, path)
    from_text = header.byte_order is None
    if from_text:
        rows = [element.count for element in header.elements]
        buffer, offset = _ascii_cells(data[header.body_start:], path, rows), 0
    else:
        buffer, offset = data, header.body_start
    elements = []
    for element in header.elements:
        runs, offset = _decode_rows(buffer, offset, element, header.byte_order, path)
        elements.append(PlyElement(element.name, element.count, element.properties, runs, from_text, path))
    if from_text and offset != len(buffer):
        raise _malformed(path, f"{(len(buffer) - offset) // _ASCII_CELL.itemsize} more values than the "
                               f"header's elements have")
    return elements


def _ascii_cells(text: bytes, path: str, rows_per_element=()) -> np.ndarray:
    """The numbers of an ascii body as bytes: consecutive native float64 cells, one per token.

    The body is parsed in pieces that end at the newlines where each element's rows would end if
    every row is one line (as writers do), each piece as integers where all its tokens are
    integers, else as floats. Face lists are integers, and numpy parses integers about four times
    faster than floats (bunny.ply: 5 ms for its 278k face values, 20 ms as floats). Pieces end at
    newlines, so the numbers are the same stream, in the same order, whatever the rows' layout.
    """
    pieces = [_ascii_numbers(piece, path) for piece in _pieces_at_rows(text, rows_per_element)]
    numbers = pieces[0] if len(pieces) == 1 else np.concatenate(pieces)
    return numbers.view(np.uint8)


_INT64 = np.iinfo(np.int64)


def _ascii_numbers(text: bytes, path: str) -> np.ndarray:
    """The whitespace-separated numbers of ``text`` as float64: each as strtod would read it."""
    integers = parse_numbers(text, np.int64)  # None: a token is a float, or not a number at all
    # strtoll saturates out-of-range integers, which as floats are read as they are
    if integers is not None and (len(integers) == 0 or (integers.min() > _INT64.min
                                                         and integers.max() < _INT64.max)):
        return integers.astype(_ASCII_CELL)  # rounds to nearest, as strtod does
    values = parse_numbers(text, _ASCII_CELL)
    if values is None:
        raise _malformed(path, "the ascii data holds a value that is not a number")
    return values


def _pieces_at_rows(text: bytes, rows_per_element) -> list:
    """``text`` cut after the line where each element's rows end, counting one row a line."""
    newlines = np.flatnonzero(np.frombuffer(text, np.uint8) == ord("\n"))
    ends = np.cumsum(np.asarray(rows_per_element, dtype=np.int64))
    ends = ends[(ends > 0) & (ends < len(newlines))]
    cuts = [0] + [int(newlines[end - 1]) + 1 for end in ends] + [len(text)]
    return [text[start:stop] for start, stop in zip(cuts, cuts[1:]) if stop > start]


def _cell(dtype: np.dtype, byte_order: str | None) -> np.dtype:
    """How a value of the declared ``dtype`` is stored: in the file's byte order, or an ascii float64 cell."""
    return _ASCII_CELL if byte_order is None else dtype.newbyteorder(byte_order)


def _decode_rows(buffer, offset: int, element: _Element, byte_order: str | None, path: str):
    """(runs of the element's rows, the offset after them), reading ``buffer`` from ``offset``.

    A run is a structured array over ``buffer`` (no copy) whose rows all have the list lengths of
    its first row; see the module docstring.
    """
    runs = []
    if not element.properties:  # rows of nothing take no bytes
        return runs, offset
    layout = _RowLayout(element, byte_order, path)
    rows_read = 0
    window = element.count  # the first guess: every row has the first row's list lengths
    while rows_read < element.count:
        lengths = layout.list_lengths(buffer, offset, rows_read)
        row = layout.row_dtype(lengths)
        take = min(element.count - rows_read, window, (len(buffer) - offset) // row.itemsize)
        block = np.frombuffer(buffer, row, take, offset)
        same = layout.leading_rows_with(block, lengths)
        runs.append(block[:same])
        rows_read += same
        offset += same * row.itemsize
        window = max(_MIN_WINDOW, 2 * same)
    return runs, offset


class _RowLayout:
    """Where the values of an element's rows are, in a body of the given byte order (None: ascii cells).

    A row is: fixed-size scalars, then for each list its count and its items, then scalars again.
    """

    def __init__(self, element: _Element, byte_order: str | None, path: str):
        self.element = element
        self.byte_order = byte_order
        self.path = path
        # per list: (its name, bytes of the scalars before its count, count cell, bytes per item)
        self.lists = []
        fixed = 0
        for prop in element.properties:
            if prop.is_list:
                self.lists.append((prop.name, fixed, _cell(prop.count_dtype, byte_order),
                                   _cell(prop.dtype, byte_order).itemsize))
                fixed = 0
            else:
                fixed += _cell(prop.dtype, byte_order).itemsize
        self.tail = fixed  # bytes of the scalars after the last list
        self.count_fields = [prop.count_field for prop in element.properties if prop.is_list]
        self.dtypes = {}  # list lengths -> row dtype

    def list_lengths(self, buffer, offset: int, row_number: int) -> tuple:
        """The lengths of the lists of the row at ``offset``; MeshError unless the row is all there."""
        lengths = []
        for name, before, count_cell, item_size in self.lists:
            offset += before
            if offset + count_cell.itemsize > len(buffer):
                raise self.ends_after(row_number)
            count = np.frombuffer(buffer, count_cell, 1, offset)[0]
            # Signed count types can hold a negative count, ascii ones any number.
            if not (0 <= count < 2 ** 63 and count == int(count)):
                raise _malformed(self.path, f"element {self.element.name!r} row {row_number + 1}: the {name} "
                                            f"list has {count:g} items")
            lengths.append(int(count))
            offset += count_cell.itemsize + item_size * lengths[-1]
        if offset + self.tail > len(buffer):
            raise self.ends_after(row_number)
        return tuple(lengths)

    def ends_after(self, rows_read: int) -> MeshError:
        return _malformed(self.path, f"the data ends in element {self.element.name!r}, after {rows_read} of its "
                                     f"{self.element.count} rows")

    def row_dtype(self, lengths: tuple) -> np.dtype:
        """The packed structured dtype of a row whose lists have ``lengths``."""
        if lengths not in self.dtypes:
            fields = []
            list_lengths = iter(lengths)
            for prop in self.element.properties:
                if prop.is_list:
                    fields.append((prop.count_field, _cell(prop.count_dtype, self.byte_order)))
                    fields.append((prop.name, _cell(prop.dtype, self.byte_order), (next(list_lengths),)))
                else:
                    fields.append((prop.name, _cell(prop.dtype, self.byte_order)))
            self.dtypes[lengths] = np.dtype(fields)
        return self.dtypes[lengths]

    def leading_rows_with(self, block: np.ndarray, lengths: tuple) -> int:
        """How many rows from the start of ``block`` have lists of ``lengths`` (the first one does).

        A row further on was read at an offset that assumed the lengths of the rows before it: only
        the leading rows that agree are known to be right.
        """
        if not lengths:
            return len(block)
        agree = block[self.count_fields[0]] == lengths[0]
        for field, length in zip(self.count_fields[1:], lengths[1:]):
            agree &= block[field] == length
        first_disagreeing = int(agree.argmin())  # 0 when all agree: the first row always does
        return first_disagreeing or len(block)


# --------------------------------------------------------------------------------------------------
# What a mesh takes from the elements


def read_ply(data: bytes, path: str) -> dict:
    """Parse PLY bytes into ``Mesh.from_arrays`` keyword arguments; MeshError naming ``path`` if malformed.

    vertices       x y z of the ``vertex`` element (required), as float64
    file_normals   its nx ny nz, or None
    vertex_colors  its red green blue (or diffuse_red ...): integer types divided by their type's
                   maximum (uchar 255 -> 1.0), float types as they are; within [0, 1]; or None
    triangles      in file order of the elements: a ``face`` element's lists (``vertex_indices``
                   or ``vertex_index``) fan-triangulated, a ``tristrips`` element's strips decoded
                   (each row one strip, -1 restarts within it)
    polygon_sizes  {corners: faces} of the face element, {"strips": rows} of the tristrips one
    Every other element and property is read past and ignored.
    """
    # Imported here: polyshade.mesh imports this module at its top.
    from polyshade.mesh import decode_tristrips, fan_triangulate, polygon_histogram

    elements = read_elements(data, path)
    vertex = next((element for element in elements if element.name == "vertex"), None)
    if vertex is None or vertex.count == 0:
        raise MeshError(f"{path}: the file has no vertices")
    positions = _vertex_columns(vertex, ("x", "y", "z"), path)
    if positions is None:
        raise MeshError(f"{path}: the vertex element has no x y z properties")

    pieces = []
    sizes = {}
    for element in elements:
        if element.name not in ("face", "tristrips") or element.count == 0:
            continue
        indices, lengths = element.lists(_index_list(element, path))
        if element.name == "face":
            if np.any(lengths < 3):
                face = int(np.flatnonzero(lengths < 3)[0])
                raise MeshError(f"{path}: face {face + 1} has {int(lengths[face])} vertices; a face needs at least 3")
            pieces.append(fan_triangulate(indices, lengths))
            sizes.update(polygon_histogram(lengths))
        else:
            pieces.append(decode_tristrips(_strips_with_restarts(indices, lengths)))
            sizes["strips"] = element.count
    triangles = _joined(pieces, np.zeros((0, 3), dtype=np.int64))
    if len(triangles) == 0:  # no face element, or strips too short to make a triangle
        raise MeshError(f"{path}: the file has no faces (no face or tristrips element with polygons)")
    return dict(vertices=positions, triangles=triangles,
                file_normals=_vertex_columns(vertex, ("nx", "ny", "nz"), path),
                vertex_colors=_vertex_colors(vertex, path), polygon_sizes=sizes)


def _vertex_columns(vertex: PlyElement, names, path: str) -> np.ndarray | None:
    """(n, 3) float64 of three scalar vertex properties, or None if the element lacks one."""
    if not all(name in vertex.properties for name in names):
        return None
    columns = np.empty((vertex.count, len(names)), dtype=np.float64)
    for k, name in enumerate(names):
        if vertex.properties[name].is_list:
            raise _malformed(path, f"the vertex property {name!r} is a list, not a number")
        columns[:, k] = vertex.values(name)
    return columns


def _vertex_colors(vertex: PlyElement, path: str) -> np.ndarray | None:
    """Vertex colours (n, 3) float64 in [0, 1] from red green blue (or diffuse_*), or None."""
    for names in (("red", "green", "blue"), ("diffuse_red", "diffuse_green", "diffuse_blue")):
        colors = _vertex_columns(vertex, names, path)
        if colors is None:
            continue
        for k, name in enumerate(names):
            dtype = vertex.properties[name].dtype
            if dtype.kind in "iu":
                colors[:, k] /= float(np.iinfo(dtype).max)  # uchar 255 -> 1.0
        if not np.all(np.isfinite(colors) & (colors >= 0.0) & (colors <= 1.0)):
            raise MeshError(f"{path}: vertex colours are not within [0, 1]")
        return colors
    return None


def _index_list(element: PlyElement, path: str) -> str:
    """The name of a face-like element's list of vertex indices: vertex_indices or vertex_index."""
    for name in ("vertex_indices", "vertex_index"):
        prop = element.properties.get(name)
        if prop is None:
            continue
        if not prop.is_list or prop.dtype.kind not in "iu":
            raise _malformed(path, f"{name} of the {element.name} element is not a list of integers")
        return name
    raise MeshError(f"{path}: the {element.name} element has no vertex_indices list")


def _strips_with_restarts(indices: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """One index stream of several strips (one per row), a -1 restart between consecutive rows."""
    return np.insert(indices.astype(np.int64), np.cumsum(lengths)[:-1], -1)
