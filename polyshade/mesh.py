"""Loading OBJ and PLY files into a :class:`Mesh`, natively: neither format goes through trimesh.

The Mesh holds the geometry exactly as the file describes it: positions in world space, polygons
fan-triangulated from their first vertex, (0,1,2), (0,2,3), ..., faces in file order (SPEC.md).

How each format is read, and why:

PLY is read by polyshade.ply (numpy only, one structured dtype per run of equal-size rows; see
its docstring); trimesh is not imported at runtime. It used to go through trimesh's PLY reader,
which cost too much and read files wrongly:

- importing trimesh takes 0.2-0.5 s, of a process whose whole budget (load a 70k-face mesh, render,
  write a PNG) is 0.6 s, and its ascii parsing takes seconds for a million faces;
- a file with only ``element tristrips`` (cow.ply) becomes an empty mesh (0 faces, and through
  ``trimesh.load(force="mesh")`` even 0 vertices) without any warning: we decode the strips;
- quads are split as (0,1,2), (2,3,0) and reordered (all first halves, then all second halves):
  we fan-triangulate the face lists in file order;
- a binary file whose faces have different sizes is read with the first face's size for every
  face, silently wrong when the byte count happens to match: we check every row's count and read
  faces of different sizes correctly.

OBJ is read by polyshade.obj (numpy, and one compiled pass for plain files; its docstring says which
lines and forms it reads), not by trimesh, because trimesh 5.2.4's OBJ reader cannot be repaired from its output:

- quads are split (0,1,2), (2,3,0) and reordered; with mixed polygon sizes the order differs again;
- ``usemtl`` chunks are grouped per material and emitted in reverse order;
- negative (relative) indices are resolved against the END of the vertex list, not against the
  vertices read so far (wrong as soon as several objects each use -1, -2, ...), and
  ``maintain_order=True`` crashes on them (IndexError in unmerge_faces);
- the index ``0`` (invalid in OBJ) is silently read as vertex 1; ``v`` lines written with a tab
  (``v\\t1 2 3``) are skipped, which shifts every later index;
- vertices are re-split and reordered by (v, vt, vn), so its indices cannot be mapped back to the
  file's face lines.
"""

from __future__ import annotations

import os
from functools import cached_property
from pathlib import Path

import numpy as np

from polyshade.camera import MAX_COORDINATE
from polyshade.errors import MeshError
from polyshade.obj import read_obj
from polyshade.ply import read_ply

SUPPORTED_EXTENSIONS = (".obj", ".ply")
_MAX_INDEX = np.iinfo(np.int32).max


# --------------------------------------------------------------------------------------------------
# The Mesh


class Mesh:
    """A triangle mesh as a file describes it; immutable after construction (arrays are read-only).

    path           str                    the source file, or "<arrays>"
    vertices       (n,3) float64          world space, as the file gives them (seam-split duplicates allowed)
    triangles      (m,3) int32            into vertices; polygons fan-triangulated from their first vertex,
                                          faces in file order
    file_normals   (n,3) float64 | None   per vertex as the file gives them (not normalised; NaN where an
                                          OBJ corner had no vn); None when the file has none
    vertex_colors  (n,3) float64 | None   linear [0,1]
    polygon_sizes  dict                   the file's polygons before triangulation: {corners: count}, plus
                                          {"strips": n} for PLY triangle strips ({3: m} for from_arrays)
    position_ids   (n,) int32             vertices at exactly equal positions share an id (welding)
    closed         bool                   after welding, ignoring degenerate triangles: every edge is used by
                                          exactly two triangles, in opposite directions
    signed_volume  float                  of the welded mesh (divergence theorem); negative = inside out
    bounds         ((3,), (3,)) float64   min and max over the vertices used by triangles
    """

    def __init__(self, path, vertices, triangles, file_normals, vertex_colors, polygon_sizes):
        # Use from_arrays or load_mesh: they validate; this only stores.
        object.__setattr__(self, "path", path)
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "triangles", triangles)
        object.__setattr__(self, "file_normals", file_normals)
        object.__setattr__(self, "vertex_colors", vertex_colors)
        object.__setattr__(self, "polygon_sizes", polygon_sizes)
        object.__setattr__(self, "_shading_cache", {})

    def __setattr__(self, name, value):
        raise AttributeError(f"Mesh is immutable (cannot set {name!r})")

    def __repr__(self):
        return f"Mesh({self.path!r}, {len(self.vertices)} vertices, {len(self.triangles)} triangles)"

    @classmethod
    def from_arrays(cls, vertices, triangles, file_normals=None, vertex_colors=None, path="<arrays>",
                    polygon_sizes=None) -> "Mesh":
        """Validate and wrap arrays (shapes as in the class docstring); raises MeshError naming ``path``."""
        path = str(path)
        vertices = _as_float_rows(vertices, "vertices", path)
        n = len(vertices)
        if not np.all(np.isfinite(vertices)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(vertices), axis=1))[0])
            raise MeshError(f"{path}: vertex {bad + 1} has a NaN or infinite coordinate {vertices[bad].tolist()}")
        if n and np.abs(vertices).max() > MAX_COORDINATE:
            bad = int(np.flatnonzero(np.abs(vertices).max(axis=1) > MAX_COORDINATE)[0])
            raise MeshError(f"{path}: vertex {bad + 1} has a coordinate beyond +-{MAX_COORDINATE:g} "
                            f"{vertices[bad].tolist()}, too large to render in float64; rescale the mesh")
        try:
            triangles = np.asarray(triangles)
        except Exception as exc:
            raise MeshError(f"{path}: triangles are not an array ({exc})") from None
        if triangles.size == 0:
            raise MeshError(f"{path}: the mesh has no faces")
        if triangles.ndim != 2 or triangles.shape[1] != 3 or not np.issubdtype(triangles.dtype, np.integer):
            raise MeshError(f"{path}: triangles must be an (m,3) integer array, got {triangles.dtype} {triangles.shape}")
        out_of_range = (triangles < 0) | (triangles >= n)
        if np.any(out_of_range):
            face = int(np.flatnonzero(np.any(out_of_range, axis=1))[0])
            raise MeshError(f"{path}: triangle {face + 1} refers to vertex index "
                            f"{int(triangles[face][out_of_range[face]][0])}, but there are {n} vertices (0..{n - 1})")
        if n > _MAX_INDEX:
            raise MeshError(f"{path}: {n} vertices are more than int32 indices can address")
        triangles = np.ascontiguousarray(triangles, dtype=np.int32)
        if file_normals is not None:
            file_normals = _as_float_rows(file_normals, "file normals", path, rows=n)
        if vertex_colors is not None:
            vertex_colors = _as_float_rows(vertex_colors, "vertex colours", path, rows=n)
            if not np.all((vertex_colors >= 0.0) & (vertex_colors <= 1.0)):
                raise MeshError(f"{path}: vertex colours must be linear RGB within [0, 1]")
        for array in (vertices, triangles, file_normals, vertex_colors):
            if array is not None:
                array.setflags(write=False)
        if polygon_sizes is None:  # arrays given as triangles
            polygon_sizes = {3: int(len(triangles))}
        return cls(path, vertices, triangles, file_normals, vertex_colors, dict(polygon_sizes))

    # Derived properties: computed on first use (a renderer that only needs triangles pays nothing).

    @cached_property
    def position_ids(self) -> np.ndarray:
        ids = weld_positions(self.vertices)
        ids.setflags(write=False)
        return ids

    @cached_property
    def closed(self) -> bool:
        return is_closed(self.position_ids[self.triangles])

    @cached_property
    def signed_volume(self) -> float:
        from polyshade.kernels.normals import signed_volume_sum

        # About the bounding box centre: the same volume, without cancellation far from the origin.
        centre = 0.5 * (self.bounds[0] + self.bounds[1])
        return float(signed_volume_sum(self.vertices, self.triangles, centre) / 6.0)

    @cached_property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        referenced = np.zeros(len(self.vertices), dtype=bool)
        referenced[self.triangles.reshape(-1)] = True
        used = self.vertices if referenced.all() else self.vertices[referenced]
        low, high = used.min(axis=0), used.max(axis=0)
        low.setflags(write=False)
        high.setflags(write=False)
        return low, high

    def shading(self, normals: str = "mean", crease_angle: float | None = None, orient_outward: bool = False):
        """The ShadingMesh for these options (see polyshade.normals); computed once per argument tuple."""
        from polyshade.normals import build_shading_mesh, validate_shading_options

        key = validate_shading_options(self, normals, crease_angle, orient_outward)
        cached = self._shading_cache.get(key)
        if cached is None:
            from polyshade.precompile import ensure_compiled

            ensure_compiled()  # the normal kernels are the first a render compiles
            cached = build_shading_mesh(self, *key)
            self._shading_cache[key] = cached
        return cached


def _as_float_rows(values, what, path, rows=None) -> np.ndarray:
    try:
        array = np.array(values, dtype=np.float64, order="C", copy=True)
    except Exception as exc:
        raise MeshError(f"{path}: {what} are not numbers ({exc})") from None
    if array.ndim != 2 or array.shape[1] != 3 or (rows is not None and len(array) != rows):
        expected = f"({rows},3)" if rows is not None else "(n,3)"
        raise MeshError(f"{path}: {what} must be an {expected} array, got shape {array.shape}")
    return array


def weld_positions(vertices: np.ndarray) -> np.ndarray:
    """(n,) int32 ids, equal exactly when the positions (n,3) float64 are exactly equal.

    Compares bit patterns (after mapping -0.0 to 0.0, which compares equal); ids are numbered in
    order of first appearance (kernels/topology.py: a hash table).
    """
    from polyshade.kernels.topology import table_size, weld_bits

    n = len(vertices)
    bits = np.ascontiguousarray(vertices + 0.0).view(np.uint64)  # -0.0 + 0.0 == +0.0
    ids = np.empty(n, dtype=np.int32)
    weld_bits(bits, ids, np.full(table_size(n), -1, np.int32), np.empty(n, np.int32))
    return ids


def is_closed(welded_triangles: np.ndarray) -> bool:
    """True when, ignoring degenerate triangles, every directed edge occurs once and so does its reverse.

    welded_triangles (m,3) int: triangles in welded ids (>= 0). A degenerate triangle has two equal ids.
    """
    from polyshade.kernels.topology import closed_surface

    t = np.ascontiguousarray(welded_triangles, dtype=np.int32)
    n = int(t.max()) + 1 if t.size else 0
    return bool(closed_surface(t, np.zeros(n + 1, np.int64), np.empty(n, np.int64), np.empty(n, np.int64),
                               np.empty(t.size, np.int32), np.empty(t.size, np.int32), np.full(n, -1, np.int64)))


# --------------------------------------------------------------------------------------------------
# Loading


def load_mesh(path) -> Mesh:
    """Read an OBJ or PLY file into a Mesh; any problem raises MeshError with one line naming the file."""
    name = str(path)
    extension = os.path.splitext(name)[1].lower()
    if extension not in SUPPORTED_EXTENSIONS:
        raise MeshError(f"{name}: unknown mesh format {extension or '(no extension)'!r}; "
                        f"supported: {', '.join(SUPPORTED_EXTENSIONS)}")
    file_path = Path(name)
    if not file_path.exists():
        raise MeshError(f"{name}: no such file")
    if file_path.is_dir():
        raise MeshError(f"{name}: is a directory, not a mesh file")
    try:
        data = file_path.read_bytes()
    except OSError as exc:
        raise MeshError(f"{name}: cannot be read ({exc.strerror or exc})") from None
    if not data.strip():
        raise MeshError(f"{name}: the file is empty")
    if extension == ".obj":
        arrays = read_obj(data, name)
    else:
        arrays = read_ply(data, name)
    return Mesh.from_arrays(**arrays, path=name)


# ---- shared helpers


def polygon_histogram(counts: np.ndarray) -> dict:
    """{corners: number of polygons} of per-polygon corner counts."""
    values, numbers = np.unique(np.asarray(counts, dtype=np.int64), return_counts=True)
    return {int(v): int(n) for v, n in zip(values, numbers)}


def fan_triangulate(indices: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Fan-triangulate polygons from their first vertex, in order: (0,1,2), (0,2,3), ...

    indices (sum(counts),) int: the polygons' vertices one after the other; counts (p,) int >= 3.
    Returns (sum(counts - 2), 3) int64.
    """
    counts = np.asarray(counts, dtype=np.int64)
    if len(counts) and np.all(counts == counts[0]):
        # All polygons of one size (only triangles, only quads): three strided copies instead of
        # the gathers below, several times faster on a million faces.
        corners = np.asarray(indices).reshape(len(counts), int(counts[0]))
        fans = np.empty((len(counts), int(counts[0]) - 2, 3), dtype=np.int64)
        fans[:, :, 0] = corners[:, :1]
        fans[:, :, 1] = corners[:, 1:-1]
        fans[:, :, 2] = corners[:, 2:]
        return fans.reshape(-1, 3)
    starts = np.zeros(len(counts), dtype=np.int64)
    np.cumsum(counts[:-1], out=starts[1:])
    per_polygon = counts - 2
    polygon = np.repeat(np.arange(len(counts)), per_polygon)
    # j = index of the triangle within its polygon
    first_triangle = np.zeros(len(counts), dtype=np.int64)
    np.cumsum(per_polygon[:-1], out=first_triangle[1:])
    j = np.arange(len(polygon)) - first_triangle[polygon]
    s = starts[polygon]
    return np.stack([indices[s], indices[s + j + 1], indices[s + j + 2]], axis=1).astype(np.int64)


def decode_tristrips(strip_indices: np.ndarray) -> np.ndarray:
    """Triangles (t,3) int64 of PLY triangle strips given as one index stream with -1 restarts.

    Triangle k of a strip s is (s[k], s[k+1], s[k+2]) for even k and (s[k+1], s[k], s[k+2]) for odd k,
    so that all keep the first one's winding; k restarts after every -1. Zero-area triangles made by
    repeated indices are kept, as OpenGL's GL_TRIANGLE_STRIP and VTK's strip decomposition keep
    them: they cover no pixel, and the closed check and the normals ignore them.
    """
    s = np.asarray(strip_indices, dtype=np.int64).reshape(-1)
    if len(s) < 3:
        return np.zeros((0, 3), dtype=np.int64)
    i = np.arange(len(s) - 2)
    valid = (s[:-2] >= 0) & (s[1:-1] >= 0) & (s[2:] >= 0)
    # k = position since the last restart: index minus (index after the latest -1 at or before it)
    restart = np.where(s < 0, np.arange(len(s)) + 1, 0)
    run_start = np.maximum.accumulate(restart)[:-2]
    k = i - run_start
    i, k = i[valid], k[valid]
    odd = (k % 2) == 1
    first = np.where(odd, s[i + 1], s[i])
    second = np.where(odd, s[i], s[i + 1])
    return np.stack([first, second, s[i + 2]], axis=1)
