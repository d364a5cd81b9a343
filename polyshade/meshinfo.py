"""What `polyshade info` reports about a mesh: counts, polygon sizes, bounds, topology, normals, camera.

`mesh_report(mesh, scene)` returns a JSON-serialisable dict (the `--json` output); `format_report`
lays it out for people. "Triangles" are the faces after fan triangulation (SPEC.md "Normals": face
means triangle everywhere); topology is judged on the welded mesh (vertices at equal positions are
one vertex, as for normals and for `closed`), ignoring degenerate triangles:

- degenerate: two equal welded corners, or zero area (|cross| <= 1e-12 of the box diagonal squared);
- duplicate: a triangle with the same three welded corners as an earlier one, in any order;
- boundary edges: used by one triangle; non-manifold edges: used by more than two;
- winding consistent: no edge is used twice in the same direction (neighbours agree on orientation);
- watertight: `Mesh.closed` (every edge used exactly twice, in opposite directions).

Polygon sizes are the file's, before triangulation (Mesh.polygon_sizes).
"""
import json
import os

import numpy as np


def topology(mesh):
    """Degenerate and duplicate triangles, boundary / non-manifold / inconsistently wound edges."""
    welded = mesh.position_ids[mesh.triangles].astype(np.int64)
    corners = mesh.vertices[mesh.triangles]
    area2 = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    low, high = mesh.bounds
    diagonal2 = float(np.sum((high - low) ** 2)) or 1.0
    repeated = (welded[:, 0] == welded[:, 1]) | (welded[:, 1] == welded[:, 2]) | (welded[:, 0] == welded[:, 2])
    degenerate = repeated | (area2 <= 1e-12 * diagonal2)
    good = welded[~degenerate]
    _, first = np.unique(np.sort(good, axis=1), axis=0, return_index=True)
    duplicates = len(good) - len(first)
    a = good.reshape(-1)
    b = good[:, [1, 2, 0]].reshape(-1)
    base = int(max(a.max(initial=0), b.max(initial=0))) + 1
    undirected, uses = np.unique(np.minimum(a, b) * base + np.maximum(a, b), return_counts=True)
    directed, directed_uses = np.unique(a * base + b, return_counts=True)
    return {
        "degenerate_triangles": int(degenerate.sum()),
        "duplicate_triangles": int(duplicates),
        "edges": int(len(undirected)),
        "boundary_edges": int((uses == 1).sum()),
        "non_manifold_edges": int((uses > 2).sum()),
        "inconsistent_edges": int((directed_uses > 1).sum()),
        "winding_consistent": bool((directed_uses == 1).all()),
    }


def mesh_report(mesh, scene=None):
    """The facts `polyshade info` prints, as a dict of plain values (JSON-serialisable)."""
    from .scene import Scene, resolve_camera

    scene = scene or Scene()
    low, high = (np.asarray(b, dtype=np.float64) for b in mesh.bounds)
    path = mesh.path
    sizes = mesh.polygon_sizes
    file_normals = None
    if mesh.file_normals is not None:
        missing = int(np.isnan(mesh.file_normals).any(axis=1).sum())
        file_normals = {"vertices_with_normal": int(len(mesh.file_normals) - missing), "missing": missing}
    closed = bool(mesh.closed)
    camera = resolve_camera(scene.camera, low, high)
    return {
        "file": path,
        "format": os.path.splitext(path)[1].lstrip(".").upper(),
        "vertices": int(len(mesh.vertices)),
        "distinct_positions": int(mesh.position_ids.max()) + 1 if len(mesh.vertices) else 0,
        "polygons": int(sum(v for k, v in sizes.items() if k != "strips")),
        "polygons_by_size": {str(k): v for k, v in sorted(sizes.items(), key=_size_order)},
        "triangles": int(len(mesh.triangles)),
        "bounding_box": {"min": low.tolist(), "max": high.tolist(), "size": (high - low).tolist(),
                         "centre": ((low + high) / 2).tolist()},
        "watertight": closed,
        "signed_volume": float(mesh.signed_volume),
        "orientation": ("outward" if mesh.signed_volume > 0 else "inside out") if closed else None,
        **topology(mesh),
        "file_normals": file_normals,
        "vertex_colors": mesh.vertex_colors is not None,
        "camera": camera.to_dict(),
        "camera_source": "scene" if scene.camera.eye is not None else "auto-framed",
    }


def _size_order(item):
    key = item[0]
    return (1, 0) if key == "strips" else (0, key)  # 3, 4, 5, ... then strips


def _vec(values):
    return "[" + ", ".join(f"{x:.6g}" for x in values) + "]"


def format_report(report):
    """The report as aligned 'key  value' lines for people."""
    sizes = report["polygons_by_size"]
    names = {"3": "triangles", "4": "quads"}
    by_size = ", ".join(f"{n} {names.get(k, k + '-gons') if k != 'strips' else 'triangle strips'}"
                        for k, n in sizes.items())
    box = report["bounding_box"]
    winding = "consistent" if report["winding_consistent"] else f"inconsistent ({report['inconsistent_edges']} edges)"
    if report["orientation"]:
        winding += f", {report['orientation']} (volume {report['signed_volume']:.6g})"
    normals = report["file_normals"]
    normals_text = "none (computed from the faces)" if normals is None else (
        f"{normals['vertices_with_normal']} vertices" + (f", {normals['missing']} without" if normals["missing"] else ""))
    rows = [
        ("file", f"{report['file']} ({report['format']})"),
        ("vertices", f"{report['vertices']} ({report['distinct_positions']} distinct positions)"),
        ("polygons", f"{report['polygons']}" + (f": {by_size}" if by_size else "")),
        ("triangles", f"{report['triangles']} (after fan triangulation)"),
        ("bounding box", f"min {_vec(box['min'])}  max {_vec(box['max'])}"),
        ("", f"size {_vec(box['size'])}  centre {_vec(box['centre'])}"),
        ("watertight", "yes" if report["watertight"] else
         f"no ({report['boundary_edges']} boundary edges, {report['non_manifold_edges']} non-manifold)"),
        ("winding", winding),
        ("degenerate", f"{report['degenerate_triangles']} triangles"),
        ("duplicates", f"{report['duplicate_triangles']} triangles"),
        ("file normals", normals_text),
        ("vertex colours", "yes" if report["vertex_colors"] else "no"),
        (f"camera ({report['camera_source']})", json.dumps(report["camera"])),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
