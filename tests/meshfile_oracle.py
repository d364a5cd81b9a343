"""An independent, deliberately plain OBJ/PLY reader: the tests' oracle for what a file describes.

It shares no code with polyshade (nor trimesh): line-by-line Python for OBJ and ascii PLY,
struct for binary PLY. Slow but obvious. read, read_obj and read_ply return positions (n,3)
float64 and fan-triangulated triangles (m,3) int64 in file order; read_obj_polygons adds what an
OBJ file says beyond that (colours, normals, each corner's v and vn).
"""

import struct

import numpy as np


def _obj_lines(path):
    """The whitespace-separated parts of every OBJ line, continuations joined and comments removed."""
    with open(path, "rb") as f:
        text = f.read().decode("latin-1")
    text = text.replace("\\\r\n", " ").replace("\\\n", " ").replace("\\\r", " ")
    for line in text.splitlines():
        parts = line.split("#", 1)[0].split()
        if parts:
            yield parts


def read_obj(path):
    vertices, triangles = [], []
    for parts in _obj_lines(path):
        if parts[0] == "v":
            vertices.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            corners = []
            for ref in parts[1:]:
                i = int(ref.split("/")[0])
                corners.append(i - 1 if i > 0 else len(vertices) + i)
            for j in range(1, len(corners) - 1):
                triangles.append((corners[0], corners[j], corners[j + 1]))
    return np.array(vertices, dtype=np.float64), np.array(triangles, dtype=np.int64).reshape(-1, 3)


def read_obj_polygons(path):
    """What read_obj leaves out: colours, normals, and the polygons before triangulation.

    Returns a dict: positions (n,3); colours (n,3), the 4th to 6th numbers of the v lines, or None
    unless every v line has at least 6 numbers (the numbers as written: no 0..255 scaling);
    normals (k,3), the vn lines; polygons, one list per f line of (v, vn) 0-based index pairs, vn
    -1 where the corner names none.
    """
    vertices, colours, normals, polygons = [], [], [], []
    for parts in _obj_lines(path):
        if parts[0] == "v":
            vertices.append([float(x) for x in parts[1:4]])
            colours.append([float(x) for x in parts[4:7]] if len(parts) >= 7 else None)
        elif parts[0] == "vn":
            normals.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            polygon = []
            for ref in parts[1:]:
                fields = ref.split("/")
                v = int(fields[0])
                vn = int(fields[2]) if len(fields) == 3 and fields[2] else 0
                polygon.append((v - 1 if v > 0 else len(vertices) + v,
                                -1 if vn == 0 else vn - 1 if vn > 0 else len(normals) + vn))
            polygons.append(polygon)
    return dict(positions=np.array(vertices, dtype=np.float64).reshape(-1, 3),
                colours=None if None in colours else np.array(colours, dtype=np.float64).reshape(-1, 3),
                normals=np.array(normals, dtype=np.float64).reshape(-1, 3), polygons=polygons)


_PLY_TYPES = {
    "char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h",
    "ushort": "H", "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I",
    "float": "f", "float32": "f", "double": "d", "float64": "d",
}


def _ply_header(data):
    end = data.index(b"end_header")
    body_start = data.index(b"\n", end) + 1
    elements = []  # [name, count, [(prop name, type) or (prop name, ("list", count type, item type))]]
    fmt = None
    for line in data[:end].decode("ascii").splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "format":
            fmt = parts[1]
        elif parts[0] == "element":
            elements.append([parts[1], int(parts[2]), []])
        elif parts[0] == "property":
            if parts[1] == "list":
                elements[-1][2].append((parts[4], ("list", parts[2], parts[3])))
            else:
                elements[-1][2].append((parts[2], parts[1]))
    return fmt, elements, body_start


def _ply_rows(data, fmt, elements, body_start):
    """Yield (element name, row dict) for every row of every element, in file order."""
    if fmt == "ascii":
        tokens = data[body_start:].decode("ascii").split()
        pos = 0
        for name, count, props in elements:
            for _ in range(count):
                row = {}
                for pname, ptype in props:
                    if isinstance(ptype, tuple):
                        n = int(tokens[pos])
                        row[pname] = [int(float(t)) for t in tokens[pos + 1:pos + 1 + n]]
                        pos += 1 + n
                    else:
                        # the declared type decides the value: "float" means float32
                        value = float(tokens[pos])
                        row[pname] = float(np.float32(value)) if ptype in ("float", "float32") else value
                        pos += 1
                yield name, row
        return
    endian = "<" if fmt == "binary_little_endian" else ">"
    pos = body_start
    for name, count, props in elements:
        if all(not isinstance(t, tuple) for _, t in props):
            # fixed-size rows: one struct format for all of them
            row_format = endian + "".join(_PLY_TYPES[t] for _, t in props)
            size = struct.calcsize(row_format)
            for values in struct.iter_unpack(row_format, data[pos:pos + size * count]):
                yield name, dict(zip((p for p, _ in props), values))
            pos += size * count
            continue
        for _ in range(count):
            row = {}
            for pname, ptype in props:
                if isinstance(ptype, tuple):
                    count_format = endian + _PLY_TYPES[ptype[1]]
                    (n,) = struct.unpack_from(count_format, data, pos)
                    pos += struct.calcsize(count_format)
                    item_format = endian + _PLY_TYPES[ptype[2]] * n
                    row[pname] = list(struct.unpack_from(item_format, data, pos))
                    pos += struct.calcsize(item_format)
                else:
                    value_format = endian + _PLY_TYPES[ptype]
                    (row[pname],) = struct.unpack_from(value_format, data, pos)
                    pos += struct.calcsize(value_format)
            yield name, row


def read_ply(path):
    with open(path, "rb") as f:
        data = f.read()
    fmt, elements, body_start = _ply_header(data)
    vertices, triangles = [], []
    for name, row in _ply_rows(data, fmt, elements, body_start):
        if name == "vertex":
            vertices.append((row["x"], row["y"], row["z"]))
        elif name == "face":
            idx = row.get("vertex_indices", row.get("vertex_index"))
            for j in range(1, len(idx) - 1):
                triangles.append((idx[0], idx[j], idx[j + 1]))
        elif name == "tristrips":
            strip = []
            for i in row["vertex_indices"]:
                if i < 0:
                    strip = []
                    continue
                strip.append(i)
                if len(strip) >= 3:
                    k = len(strip) - 3
                    a, b, c = strip[k], strip[k + 1], strip[k + 2]
                    triangles.append((a, b, c) if k % 2 == 0 else (b, a, c))
    return np.array(vertices, dtype=np.float64), np.array(triangles, dtype=np.int64).reshape(-1, 3)


def read(path):
    path = str(path)
    return read_obj(path) if path.lower().endswith(".obj") else read_ply(path)


def surface_area(vertices, triangles):
    p = vertices[triangles]
    return 0.5 * float(np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())
