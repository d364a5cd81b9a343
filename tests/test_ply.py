"""polyshade.ply: the shared PLY files against trimesh's reader, round trips of generated files in
every encoding and type, malformed files, and guards that the vectorised paths are taken."""

import struct
import subprocess
import sys
import warnings
from collections import Counter
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from polyshade.errors import MeshError
from polyshade.mesh import load_mesh
from polyshade.ply import read_elements, read_ply
from test_mesh import shared

ENCODINGS = ["ascii", "binary_little_endian", "binary_big_endian"]

# The test's own table of PLY types (independent of polyshade.ply's): numpy type, struct code.
TYPES = {
    "char": ("i1", "b"), "int8": ("i1", "b"), "uchar": ("u1", "B"), "uint8": ("u1", "B"),
    "short": ("i2", "h"), "int16": ("i2", "h"), "ushort": ("u2", "H"), "uint16": ("u2", "H"),
    "int": ("i4", "i"), "int32": ("i4", "i"), "uint": ("u4", "I"), "uint32": ("u4", "I"),
    "float": ("f4", "f"), "float32": ("f4", "f"), "double": ("f8", "d"), "float64": ("f8", "d"),
}
INTEGER_TYPES = [name for name, (dtype, _) in TYPES.items() if dtype[0] in "iu"]


# --------------------------------------------------------------------------------------------------
# A PLY writer for the tests


@dataclass
class Element:
    """An element to write: properties are (name, type) or (name, count type, item type); rows hold
    one value per property, a sequence for a list."""

    name: str
    properties: list
    rows: list

    def expected(self, name):
        """What the reader should give for a property: values (n,) or (items, lengths), declared types."""
        k = [p[0] for p in self.properties].index(name)
        prop = self.properties[k]
        dtype = np.dtype(TYPES[prop[-1]][0])
        if len(prop) == 2:
            return np.array([row[k] for row in self.rows], dtype=dtype)
        items = [v for row in self.rows for v in row[k]]
        return np.array(items, dtype=dtype), np.array([len(row[k]) for row in self.rows], dtype=np.int64)


def ply_file(encoding, elements, newline="\n", comments=("written by tests/test_ply.py",)):
    """The bytes of a PLY file with these elements; ascii values as Python's repr (exact for float64)."""
    lines = ["ply", f"format {encoding} 1.0"] + [f"comment {c}" for c in comments]
    lines.append("obj_info the obj_info line is skipped too")
    for element in elements:
        lines.append(f"element {element.name} {len(element.rows)}")
        for prop in element.properties:
            lines.append(f"property {prop[1]} {prop[0]}" if len(prop) == 2
                         else f"property list {prop[1]} {prop[2]} {prop[0]}")
    lines.append("end_header")
    head = (newline.join(lines) + newline).encode()
    if encoding == "ascii":
        rows = (" ".join(_ascii_tokens(element, row)) for element in elements for row in element.rows)
        return head + "".join(row + newline for row in rows).encode()
    order = "<" if encoding == "binary_little_endian" else ">"
    return head + b"".join(_binary_row(element, row, order) for element in elements for row in element.rows)


def _ascii_tokens(element, row):
    for prop, value in zip(element.properties, row):
        values = [value] if len(prop) == 2 else [len(value), *value]
        yield from (repr(float(v)) if isinstance(v, float) else str(int(v)) for v in values)


def _binary_row(element, row, order):
    out = b""
    for prop, value in zip(element.properties, row):
        if len(prop) == 2:
            out += struct.pack(order + TYPES[prop[1]][1], value)
        else:
            out += struct.pack(order + TYPES[prop[1]][1] + TYPES[prop[2]][1] * len(value), len(value), *value)
    return out


def fan(polygons):
    """Fan triangles in file order, spelled out."""
    return [(p[0], p[j], p[j + 1]) for p in polygons for j in range(1, len(p) - 1)]


def triangle_mesh(encoding, vertices, faces, count_type="uchar", index_type="int", newline="\n"):
    return ply_file(encoding, [
        Element("vertex", [("x", "float"), ("y", "float"), ("z", "float")], vertices),
        Element("face", [("vertex_indices", count_type, index_type)], [(list(f),) for f in faces])], newline)


SQUARE = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.5, 1.5, 0.0)]

# Hand-written ascii files: header lines (after format) and the body.
XYZ = "property float x\nproperty float y\nproperty float z\n"
FACES = "element face 1\nproperty list uchar int vertex_indices\n"


def ascii_ply(header, body="0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"):
    return ("ply\nformat ascii 1.0\n" + header + "end_header\n" + body).encode()


# --------------------------------------------------------------------------------------------------
# The shared meshes, against trimesh's reader (used here only as an independent cross-check)

SHARED_PLY = ["bunny.ply", "cow.ply", "cycloidal.ply", "horse.ply", "turbineblade.ply"]


@pytest.fixture(scope="module")
def decoded():
    """name -> (our elements by name, our read_ply arrays, trimesh's raw elements), each read once."""
    cache = {}

    def get(name):
        if name not in cache:
            load_ply = pytest.importorskip("trimesh.exchange.ply").load_ply
            path = shared(name)
            data = path.read_bytes()
            with warnings.catch_warnings(), open(path, "rb") as f:
                warnings.simplefilter("ignore")
                raw = load_ply(f)["metadata"]["_ply_raw"]
            cache[name] = ({e.name: e for e in read_elements(data, name)}, read_ply(data, name), raw)
        return cache[name]

    return get


def trimesh_column(raw_element, name):
    """A property as trimesh decoded it: (n,) values, or (n, k) list items (it needs equal lengths)."""
    data = raw_element["data"]
    column = data[name]
    if isinstance(data, dict):  # ascii: a dict of (n, 1) columns and (n, k) lists
        column = np.asarray(column)
        return column if "$LIST" in raw_element["properties"][name] else column.reshape(-1)
    return column["f1"] if column.dtype.names else column  # binary lists are (count f0, items f1)


@pytest.mark.parametrize("name", SHARED_PLY)
def test_shared_ply_decodes_as_trimesh_decodes(decoded, name):
    ours, _, raw = decoded(name)
    assert list(ours) == list(raw)
    for element_name, raw_element in raw.items():
        element = ours[element_name]
        assert element.count == raw_element["length"]
        assert list(element.properties) == list(raw_element["properties"])
        for prop in element.properties.values():
            theirs = trimesh_column(raw_element, prop.name)
            if prop.is_list:
                items, lengths = element.lists(prop.name)
                assert np.all(lengths == theirs.shape[1])
                np.testing.assert_array_equal(items.reshape(theirs.shape), theirs)
            else:
                values = element.values(prop.name)
                assert values.dtype.newbyteorder("=") == theirs.dtype.newbyteorder("=")
                np.testing.assert_array_equal(values, theirs)


@pytest.mark.parametrize("name", SHARED_PLY)
def test_shared_ply_vertices_bit_for_bit(decoded, name):
    _, arrays, raw = decoded(name)
    vertex = raw["vertex"]
    expected = np.column_stack([trimesh_column(vertex, axis).astype(np.float64) for axis in "xyz"])
    assert arrays["vertices"].dtype == np.float64
    np.testing.assert_array_equal(arrays["vertices"].view(np.uint64), expected.view(np.uint64))


@pytest.mark.parametrize("name", SHARED_PLY)
def test_shared_ply_triangles_from_trimesh_lists(decoded, name):
    from polyshade.mesh import decode_tristrips

    _, arrays, raw = decoded(name)
    if "tristrips" in raw:  # cow.ply: one strip
        expected = decode_tristrips(trimesh_column(raw["tristrips"], "vertex_indices").reshape(-1))
    else:
        expected = fan(trimesh_column(raw["face"], "vertex_indices").tolist())
    np.testing.assert_array_equal(arrays["triangles"], expected)


def test_shared_ply_colours_and_normals(decoded):
    _, cycloidal, raw = decoded("cycloidal.ply")
    expected = np.column_stack([trimesh_column(raw["vertex"], c) for c in ("red", "green", "blue")]) / 255.0
    np.testing.assert_array_equal(cycloidal["vertex_colors"], expected)
    _, horse, raw = decoded("horse.ply")
    expected = np.column_stack([trimesh_column(raw["vertex"], c).astype(np.float64) for c in ("nx", "ny", "nz")])
    np.testing.assert_array_equal(horse["file_normals"], expected)


@pytest.mark.parametrize("name", SHARED_PLY)
def test_shared_ply_elements_are_one_run_each(decoded, name):
    """The speed guard: every element of the shared files (all faces of one size) is one numpy read."""
    ours, _, _ = decoded(name)
    assert all(len(element.runs) == 1 for element in ours.values())


# --------------------------------------------------------------------------------------------------
# Round trips


def _extreme_values(type_name):
    dtype = np.dtype(TYPES[type_name][0])
    if dtype.kind in "iu":
        limits = np.iinfo(dtype)
        return [int(limits.min), int(limits.max), 0]
    limits = np.finfo(dtype)
    return [float(limits.max), float(limits.smallest_subnormal), -0.0]


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_every_type_round_trips(encoding):
    """A property of every type name, and a list of every (count type, item type) pair, at their extremes."""
    scalars = Element("scalars", [(f"s_{t}", t) for t in TYPES],
                      [tuple(_extreme_values(t)[row] for t in TYPES) for row in range(3)])
    pairs = [(c, t) for c in INTEGER_TYPES for t in TYPES]
    lists = Element("lists", [(f"l_{c}_{t}", c, t) for c, t in pairs],
                    [tuple(_extreme_values(t)[:n] for _, t in pairs) for n in (0, 1, 3, 2)])
    elements = read_elements(ply_file(encoding, [scalars, lists]), "types.ply")
    assert [e.name for e in elements] == ["scalars", "lists"]
    for prop in scalars.properties:
        values = elements[0].values(prop[0])
        assert values.dtype.newbyteorder("=") == np.dtype(TYPES[prop[1]][0])
        np.testing.assert_array_equal(values, scalars.expected(prop[0]))
    for prop in lists.properties:
        items, lengths = elements[1].lists(prop[0])
        expected_items, expected_lengths = lists.expected(prop[0])
        assert items.dtype.newbyteorder("=") == expected_items.dtype
        np.testing.assert_array_equal(items, expected_items)
        np.testing.assert_array_equal(lengths, expected_lengths)


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_runs_of_polygon_sizes_in_file_order(encoding):
    """Blocks of quads, triangles and pentagons: read right, and as one numpy read per block."""
    rng = np.random.default_rng(1)
    sizes = [4] * 300 + [3] * 500 + [5] * 200 + [3] * 7 + [4]
    faces = [tuple(rng.integers(0, len(SQUARE), size)) for size in sizes]
    data = triangle_mesh(encoding, SQUARE, faces)
    arrays = read_ply(data, "runs.ply")
    np.testing.assert_array_equal(arrays["triangles"], fan(faces))
    assert arrays["polygon_sizes"] == {3: 507, 4: 301, 5: 200}
    face = read_elements(data, "runs.ply")[1]
    assert len(face.runs) == 5


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_polygon_size_changing_at_every_row(encoding):
    faces = [tuple(range(3 + k % 3)) for k in range(100)]
    data = triangle_mesh(encoding, SQUARE, faces, count_type="ushort", index_type="uint")
    np.testing.assert_array_equal(read_ply(data, "alternating.ply")["triangles"], fan(faces))
    assert len(read_elements(data, "alternating.ply")[1].runs) == 100


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_crlf_lines(encoding):
    """Header lines (and ascii rows) ending in \\r\\n; a binary body starts right after end_header\\r\\n."""
    data = triangle_mesh(encoding, SQUARE, [(0, 1, 2, 3)], newline="\r\n")
    header = data[:data.index(b"end_header\r\n")]
    assert header.count(b"\n") == header.count(b"\r\n") == 10
    arrays = read_ply(data, "crlf.ply")
    np.testing.assert_array_equal(arrays["triangles"], [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(arrays["vertices"], SQUARE)


def test_ascii_rows_are_a_stream_of_numbers():
    """The format separates values by whitespace; rows need not be one per line."""
    data = ascii_ply("element vertex 3\n" + XYZ + "element face 2\nproperty list uchar int vertex_indices\n",
                     "0 0 0 1 0 0\n\n0\t1 0\n3 0 1\n2 3 2 1 0\n")
    np.testing.assert_array_equal(read_ply(data, "stream.ply")["triangles"], [[0, 1, 2], [2, 1, 0]])


def test_tristrips_rows_are_separate_strips():
    strips = Element("tristrips", [("vertex_indices", "int", "int")], [([0, 1, 2, 3, -1, 4, 2, 3],), ([1, 2, 3],)])
    vertex = Element("vertex", [("x", "float"), ("y", "float"), ("z", "float")], SQUARE)
    face = Element("face", [("vertex_indices", "uchar", "int")], [([4, 3, 2],)])
    arrays = read_ply(ply_file("binary_little_endian", [vertex, face, strips]), "strips.ply")
    # elements in file order: the face, then strip 1 (restarting at -1), then strip 2 (not joined to strip 1)
    np.testing.assert_array_equal(arrays["triangles"], [[4, 3, 2], [0, 1, 2], [2, 1, 3], [4, 2, 3], [1, 2, 3]])
    assert arrays["polygon_sizes"] == {3: 1, "strips": 2}


def test_vertex_index_and_diffuse_colours_and_float_colours():
    vertex = Element("vertex", [("x", "double"), ("y", "double"), ("z", "double"), ("diffuse_red", "ushort"),
                                ("diffuse_green", "float"), ("diffuse_blue", "uchar")],
                     [(*v, 65535, 0.25, 51) for v in SQUARE])
    face = Element("face", [("vertex_index", "uint", "ushort")], [([0, 1, 2],)])
    arrays = read_ply(ply_file("binary_big_endian", [vertex, face]), "diffuse.ply")
    np.testing.assert_array_equal(arrays["vertex_colors"], [[1.0, 0.25, 0.2]] * len(SQUARE))
    assert arrays["file_normals"] is None


# ---- a property test: random files of every kind

SCALAR_TYPES = st.sampled_from(sorted(TYPES))


def value(type_name):
    """Any value of a PLY type (floats: NaN and infinities included)."""
    dtype = np.dtype(TYPES[type_name][0])
    if dtype.kind in "iu":
        limits = np.iinfo(dtype)
        return st.integers(int(limits.min), int(limits.max))
    return st.floats(width=32) if dtype.itemsize == 4 else st.floats()


def unit_value(type_name):
    """A colour channel value: the whole range of an unsigned type, [0, 1] for floats."""
    dtype = np.dtype(TYPES[type_name][0])
    if dtype.kind in "iu":
        return st.integers(0, int(np.iinfo(dtype).max))
    return st.floats(0.0, 1.0, width=8 * dtype.itemsize)


@st.composite
def extra_properties(draw, prefix):
    """Properties nobody reads: scalars and lists of any types."""
    props = []
    for k in range(draw(st.integers(0, 3))):
        if draw(st.booleans()):
            props.append((f"{prefix}{k}", draw(SCALAR_TYPES)))
        else:
            props.append((f"{prefix}{k}", draw(st.sampled_from(["uchar", "ushort", "uint", "char", "int"])),
                          draw(SCALAR_TYPES)))
    return props


def draw_rows(draw, properties, count, strategies):
    """count rows for properties; strategies: property name -> strategy of its value (row) for some."""
    rows = []
    for _ in range(count):
        row = []
        for prop in properties:
            if prop[0] in strategies:
                row.append(draw(strategies[prop[0]]))
            elif len(prop) == 2:
                row.append(draw(value(prop[1])))
            else:
                row.append(draw(st.lists(value(prop[2]), max_size=4)))
        rows.append(tuple(row))
    return rows


@st.composite
def extra_element(draw, name):
    properties = draw(extra_properties("p"))
    return Element(name, properties, draw_rows(draw, properties, draw(st.integers(0, 3)), {}))


@dataclass
class MeshFile:
    encoding: str
    newline: str
    elements: list
    polygons: list
    color_names: tuple  # the vertex colour properties, red green blue, or ()

    def element(self, name):
        return next(e for e in self.elements if e.name == name)


@st.composite
def mesh_files(draw):
    """A random mesh file: any encoding and line ending, positions of any type, maybe normals and
    colours, extra properties (scalars, lists) anywhere, extra elements before, between and after,
    polygons of 3-6 corners (of one size in half the files), every list count and index type."""
    n = draw(st.integers(1, 12))
    position = draw(SCALAR_TYPES)
    vertex_props = [(axis, position) for axis in "xyz"]
    if draw(st.booleans()):
        vertex_props += [(axis, draw(st.sampled_from(["float", "double"]))) for axis in ("nx", "ny", "nz")]
    colors = {}
    if draw(st.booleans()):
        prefix = draw(st.sampled_from(["", "diffuse_"]))
        for channel in ("red", "green", "blue"):
            type_name = draw(st.sampled_from(["uchar", "uint8", "ushort", "uint", "float", "double"]))
            vertex_props.append((prefix + channel, type_name))
            colors[prefix + channel] = unit_value(type_name)
    vertex_props = draw(st.permutations(vertex_props + draw(extra_properties("v"))))
    vertex = Element("vertex", vertex_props, draw_rows(draw, vertex_props, n, colors))

    sizes = st.just(draw(st.integers(3, 6))) if draw(st.booleans()) else st.integers(3, 6)
    polygon = sizes.flatmap(lambda size: st.lists(st.integers(0, n - 1), min_size=size, max_size=size))
    index = ("vertex_indices", draw(st.sampled_from(["uchar", "ushort", "uint", "uint8", "uint16", "uint32"])),
             draw(st.sampled_from(["int", "uint", "int32", "uint32", "uchar", "short"])))
    before = draw(extra_properties("a"))
    face_props = before + [index] + draw(extra_properties("b"))
    face_rows = draw_rows(draw, face_props, draw(st.integers(1, 8)), {"vertex_indices": polygon})
    face = Element("face", face_props, face_rows)

    elements = [draw(extra_element("first")), vertex, draw(extra_element("between")), face,
                draw(extra_element("last"))]
    return MeshFile(draw(st.sampled_from(ENCODINGS)), draw(st.sampled_from(["\n", "\r\n"])),
                    elements,
                    [row[len(before)] for row in face_rows], tuple(colors))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(mesh_files())
def test_generated_files_round_trip(mesh):
    data = ply_file(mesh.encoding, mesh.elements, mesh.newline)
    decoded = read_elements(data, "generated.ply")
    assert [e.name for e in decoded] == [e.name for e in mesh.elements]
    for ours, written in zip(decoded, mesh.elements):
        assert ours.count == len(written.rows)
        for prop in written.properties:
            if len(prop) == 2:
                np.testing.assert_array_equal(ours.values(prop[0]), written.expected(prop[0]))
            else:
                for got, expected in zip(ours.lists(prop[0]), written.expected(prop[0])):
                    np.testing.assert_array_equal(got, expected)

    arrays = read_ply(data, "generated.ply")
    vertex = mesh.element("vertex")

    def columns(names):
        return np.column_stack([vertex.expected(name).astype(np.float64) for name in names])

    np.testing.assert_array_equal(arrays["vertices"], columns("xyz"))
    np.testing.assert_array_equal(arrays["triangles"], np.array(fan(mesh.polygons)).reshape(-1, 3))
    assert arrays["polygon_sizes"] == dict(Counter(len(p) for p in mesh.polygons))
    if any(prop[0] == "nx" for prop in vertex.properties):
        np.testing.assert_array_equal(arrays["file_normals"], columns(("nx", "ny", "nz")))
    else:
        assert arrays["file_normals"] is None
    if mesh.color_names:
        scale = [np.iinfo(vertex.expected(c).dtype).max if vertex.expected(c).dtype.kind == "u" else 1.0
                 for c in mesh.color_names]
        np.testing.assert_array_equal(arrays["vertex_colors"], columns(mesh.color_names) / scale)
    else:
        assert arrays["vertex_colors"] is None


# --------------------------------------------------------------------------------------------------
# Malformed files

@pytest.mark.parametrize("data, message", [
    # the header
    (b"ply\nformat ascii 1.0\nelement vertex 3\n" + XYZ.encode(), "no end_header line"),
    (b"ply\nformat ascii 1.0\nelement vertex 3\n" + XYZ.encode() + b"0 0 0\n1 0 0\n0 1 0\n",
     r"header line 7: '0 0 0' is not a header line"),
    (b"ply\nformat binary_little_endian 1.0\nelement vertex 1\n" + XYZ.encode() + b"\xff\xfe\x00\n",
     "header line 7 is not ASCII text; is end_header missing"),
    (ascii_ply("element vertex 3\nproperty float16 x\n"), "header line 4: unknown property type 'float16'"),
    (ascii_ply("element vertex 3\n" + XYZ + "element face 1\nproperty list float int vertex_indices\n"),
     "the count type of list 'vertex_indices' is 'float', not an integer type"),
    (ascii_ply("element vertex 3\n" + XYZ + "element face 1\nproperty list uchar int\n"),
     "is not 'property TYPE NAME' or 'property list COUNTTYPE ITEMTYPE NAME'"),
    (ascii_ply("element vertex 3.5\n" + XYZ + FACES), "the count of element 'vertex' is '3.5', not a non-negative"),
    (ascii_ply("element vertex -3\n" + XYZ + FACES), "'-3', not a non-negative integer"),
    (ascii_ply("element vertex three\n" + XYZ + FACES), "'three', not a non-negative integer"),
    (ascii_ply("element vertex\n" + XYZ + FACES), "is not 'element NAME COUNT'"),
    (ascii_ply("element vertex 3\n" + XYZ + "element vertex 3\n" + XYZ), "element 'vertex' is declared twice"),
    (ascii_ply("element vertex 3\n" + XYZ + "property float x\n"), "property 'x' is declared twice"),
    (ascii_ply("property float x\nelement vertex 3\n" + XYZ), "a property before any element line"),
    (b"ply\nformat ascii 2.0\nend_header\n", "unsupported PLY version '2.0'"),
    (b"ply\nformat binary 1.0\nend_header\n", "unknown format 'binary'"),
    (b"ply\nformat ascii 1.0\nformat ascii 1.0\nend_header\n", "a second format line"),
    (b"ply\nelement vertex 0\nend_header\n", "end_header before any format line"),
    (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nsize 3\nend_header\n",
     "header line 5: 'size 3' is not a header line"),
    (b"plywood\n", "not a PLY file"),
    # the body
    (ascii_ply("element vertex 3\n" + XYZ + "element face 2\nproperty list uchar int vertex_indices\n"),
     r"the data ends in element 'face', after 1 of its 2 rows"),
    (ascii_ply("element vertex 4\n" + XYZ + FACES), r"the data ends in element 'face', after 0 of its 1 rows"),
    (ascii_ply("element vertex 3\n" + XYZ + FACES, "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n9\n"),
     "1 more values than the header's elements have"),
    (ascii_ply("element vertex 3\n" + XYZ + FACES, "0 0 0\n1 0 0\n0 1 x\n3 0 1 2\n"), "not a number"),
    (ascii_ply("element vertex 3\n" + XYZ + FACES, "0 0 0\n1 0 0\n0 1 0\n3.5 0 1 2\n"),
     r"element 'face' row 1: the vertex_indices list has 3.5 items"),
    (ascii_ply("element vertex 3\n" + XYZ + FACES, "0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n"),
     r"element 'face': vertex_indices value 1.5 is not an integer within int32's range -2147483648\.\.2147483647"),
    (ascii_ply("element vertex 3\nproperty uchar x\nproperty float y\nproperty float z\n" + FACES,
               "0 0 0\n256 0 0\n0 1 0\n3 0 1 2\n"), "x value 256 is not an integer within uint8's range 0..255"),
    # what a mesh needs
    (ascii_ply("element face 1\nproperty list uchar int vertex_indices\n", "3 0 1 2\n"), "the file has no vertices"),
    (ascii_ply("element vertex 0\n" + XYZ + FACES, "3 0 1 2\n"), "the file has no vertices"),
    (ascii_ply("element vertex 3\nproperty float x\nproperty float y\n" + FACES, "0 0\n1 0\n0 1\n3 0 1 2\n"),
     "the vertex element has no x y z properties"),
    (ascii_ply("element vertex 3\nproperty list uchar float x\nproperty float y\nproperty float z\n" + FACES,
               "1 0 0 0\n1 1 0 0\n1 0 1 0\n3 0 1 2\n"), "the vertex property 'x' is a list"),
    (ascii_ply("element vertex 3\n" + XYZ + "element face 1\nproperty list uchar int corners\n"),
     "the face element has no vertex_indices list"),
    (ascii_ply("element vertex 3\n" + XYZ + "element face 1\nproperty list uchar float vertex_indices\n"),
     "vertex_indices of the face element is not a list of integers"),
    (ascii_ply("element vertex 3\n" + XYZ + FACES, "0 0 0\n1 0 0\n0 1 0\n2 0 1\n"),
     "face 1 has 2 vertices; a face needs at least 3"),
    (ascii_ply("element vertex 3\n" + XYZ + "element tristrips 1\nproperty list int int vertex_indices\n",
               "0 0 0\n1 0 0\n0 1 0\n4 0 1 -1 2\n"), "the file has no faces"),
    (ascii_ply("element vertex 3\n" + XYZ + "element face 0\nproperty list uchar int vertex_indices\n",
               "0 0 0\n1 0 0\n0 1 0\n"), "the file has no faces"),
    (ascii_ply("element vertex 3\n" + XYZ + "property uchar red\nproperty uchar green\nproperty float blue\n" + FACES,
               "0 0 0 0 0 2\n1 0 0 0 0 0\n0 1 0 0 0 0\n3 0 1 2\n"), "vertex colours are not within"),
])
def test_malformed_files(data, message):
    with pytest.raises(MeshError, match=message) as info:
        read_ply(data, "bad.ply")
    text = str(info.value)
    assert text.startswith("bad.ply: ") and "\n" not in text and len(text) < 300


def test_truncated_binary_everywhere_in_the_body():
    """Cut anywhere after the header: an error naming the element; trailing bytes are fine."""
    data = triangle_mesh("binary_little_endian", SQUARE, [(0, 1, 2, 3), (1, 2, 4)])
    body = data.index(b"end_header\n") + len(b"end_header\n")
    for cut in range(body, len(data)):
        element = "vertex" if cut < body + 12 * len(SQUARE) else "face"
        with pytest.raises(MeshError, match=rf"truncated PLY \(the data ends in element '{element}', after"):
            read_ply(data[:cut], "cut.ply")
    assert len(read_ply(data + b"\x00trailing bytes", "long.ply")["triangles"]) == 3


def test_binary_negative_list_count():
    data = triangle_mesh("binary_big_endian", SQUARE, [(0, 1, 2)], count_type="char")
    data = data[:-13] + struct.pack(">b3i", -3, 0, 1, 2)
    with pytest.raises(MeshError, match="row 1: the vertex_indices list has -3 items"):
        read_ply(data, "negative.ply")


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_index_out_of_range_is_caught_by_the_mesh(tmp_path, encoding):
    path = tmp_path / "range.ply"
    path.write_bytes(triangle_mesh(encoding, SQUARE, [(0, 1, 5)]))
    with pytest.raises(MeshError, match=r"triangle 1 refers to vertex index 5, but there are 5 vertices"):
        load_mesh(path)


# --------------------------------------------------------------------------------------------------
# Guards: the vectorised paths are taken, trimesh is not imported


def test_large_uniform_elements_are_one_run_each():
    """200k triangles, extra properties and elements: every element is decoded in one numpy read."""
    rng = np.random.default_rng(2)
    n, m = 100_000, 200_000
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n"
              f"property float z\nproperty uchar quality\nelement face {m}\nproperty list uchar int vertex_indices\n"
              f"property list ushort float texcoord\nelement camera 1\nproperty double focal\nend_header\n").encode()
    vertices = np.zeros(n, dtype=[("xyz", "<f4", 3), ("quality", "u1")])
    vertices["xyz"] = rng.normal(size=(n, 3))
    faces = np.zeros(m, dtype=[("n", "u1"), ("v", "<i4", 3), ("k", "<u2"), ("uv", "<f4", 6)])
    faces["n"], faces["v"], faces["k"] = 3, rng.integers(0, n, (m, 3)), 6
    data = header + vertices.tobytes() + faces.tobytes() + np.float64(35.0).tobytes()
    elements = read_elements(data, "big.ply")
    assert [len(e.runs) for e in elements] == [1, 1, 1]
    assert elements[2].values("focal")[0] == 35.0
    arrays = read_ply(data, "big.ply")
    np.testing.assert_array_equal(arrays["triangles"], faces["v"])
    np.testing.assert_array_equal(arrays["vertices"], vertices["xyz"])


def test_loading_a_ply_does_not_import_trimesh(tmp_path):
    path = tmp_path / "square.ply"
    path.write_bytes(triangle_mesh("binary_little_endian", SQUARE, [(0, 1, 2, 3)]))
    code = (f"import sys, polyshade.mesh as m; mesh = m.load_mesh({str(path)!r}); "
            f"print(len(mesh.triangles), 'trimesh' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert result.stdout.split() == ["2", "False"]


# ---- ascii bodies parsed in pieces (integers where a piece has only integers)

_ascii_token = st.one_of(
    st.integers(-10**6, 10**6).map(str),
    st.integers(-2**70, 2**70).map(str),  # beyond int64: strtoll saturates, strtod rounds
    st.floats(allow_nan=False, allow_infinity=False, width=64).map(repr),
    st.sampled_from(["+3", "007", "-0", "1e3", "2.", ".5", "nan", "inf", "-inf", "9007199254740993"]),
)


@given(lines=st.lists(st.lists(_ascii_token, min_size=0, max_size=6), min_size=1, max_size=12),
       rows=st.lists(st.integers(0, 8), max_size=4),
       blank=st.sampled_from([" ", "  ", "\t", " \r"]))
@example(lines=[["0.5", "1"], ["3", "99999999999999999999", "-4"]], rows=[1], blank=" ")  # saturates
@example(lines=[["3", "0", "1", "2"], ["3", "9007199254740993", "1", "2"]], rows=[1, 1], blank=" ")
def test_ascii_pieces_read_the_same_numbers_as_one_float_parse(lines, rows, blank):
    from polyshade.ply import _ascii_cells

    text = "\n".join(blank.join(tokens) for tokens in lines).encode() + b"\n"
    if text.isspace():
        return  # numpy reads a blank string as one garbage value; such a body is empty here
    expected = np.fromstring(text, dtype=np.float64, sep=" ")
    cells = _ascii_cells(text, "t.ply", rows).view(np.float64)
    np.testing.assert_array_equal(cells, expected)
