"""Write polyshade's sample meshes (OBJ) from `polyshade.primitives`.

    python meshes/make_meshes.py

writes meshes/*.obj and the bundled default mesh polyshade/data/icosphere3.obj. Deterministic:
no timestamps, no randomness, fixed number formatting, so a second run gives byte-identical files
(and `git diff` after a run shows only real changes). meshes/README.md says what each mesh shows.

Format: a comment header, then `v x y z` lines with coordinates printed as `%.9g` (9 significant
digits: round-trips float32 exactly and float64 to within 5e-9 relative, far below a pixel, while keeping
the largest file under 200 kB), then `f a b c` lines, 1-based, in generator order, wound
counter-clockwise seen from outside.
"""
import math
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from polyshade import primitives  # noqa: E402


def rotation_x(angle_deg):
    """(3, 3) rotation about +x by angle_deg (right-handed: +y turns towards +z for angle > 0)."""
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def obj_text(vertices, triangles, header):
    """OBJ text of a triangle mesh: header comment lines, `v` lines (%.9g), 1-based `f` lines."""
    lines = [f"# {line}" for line in header]
    lines.append(f"# {len(vertices)} vertices, {len(triangles)} triangles")
    # + 0.0 turns -0.0 into 0.0 so that no "-0" appears in the files.
    lines += ["v %.9g %.9g %.9g" % tuple(row) for row in (vertices + 0.0).tolist()]
    lines += ["f %d %d %d" % tuple(row) for row in (triangles.astype(np.int64) + 1).tolist()]
    return "\n".join(lines) + "\n"


def sample_meshes():
    """[(relative path, call description, (vertices, triangles))] of every file this script writes."""
    meshes = [(f"meshes/icosphere{level}.obj", f"icosphere({level})", primitives.icosphere(level))
              for level in range(5)]
    meshes += [
        ("meshes/uv_sphere.obj", "uv_sphere(16, 32)", primitives.uv_sphere(16, 32)),
        ("meshes/torus.obj", "torus(1.0, 0.35, 48, 24)", primitives.torus(1.0, 0.35, 48, 24)),
        ("meshes/cube.obj", "cube(2.0)", primitives.cube(2.0)),
        ("meshes/ellipsoid.obj", "ellipsoid(3, (1.2, 0.8, 0.6))", primitives.ellipsoid(3, (1.2, 0.8, 0.6))),
    ]
    # The bowl opens towards +y; tilt its opening 35 degrees towards +z so that a camera on +z (the
    # default auto-framing direction) looks into it and sees the front rim hide part of the inside.
    bowl_vertices, bowl_triangles = primitives.bowl(1.0, 0.2, 12, 48)
    meshes.append(("meshes/bowl.obj", "bowl(1.0, 0.2, 12, 48), rotated 35 degrees about +x",
                   (bowl_vertices @ rotation_x(35.0).T, bowl_triangles)))
    meshes.append(("polyshade/data/icosphere3.obj", "icosphere(3): the CLI's default mesh",
                   primitives.icosphere(3)))
    return meshes


def main():
    for relative, description, (vertices, triangles) in sample_meshes():
        path = ROOT / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        header = ["polyshade sample mesh, written by meshes/make_meshes.py (do not edit)",
                  f"polyshade.primitives.{description}"]
        # newline="\n": the same bytes on every platform.
        with open(path, "w", encoding="ascii", newline="\n") as f:
            f.write(obj_text(vertices, triangles, header))
        print(f"{relative}: {len(vertices)} vertices, {len(triangles)} triangles, {path.stat().st_size} bytes")


if __name__ == "__main__":
    main()
