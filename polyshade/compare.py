"""The shading methods side by side (the lecture's comparison slide, from any mesh), optionally with
a row of error heat maps against Phong shading or against the exact ray-cast of a sphere.

`compare(mesh, scene, modes, diff_to=...)` renders the mesh once per mode (the mesh is prepared
once: its ShadingMesh is cached), and returns the grid image with the error figures (SPEC.md
"Error figures", polyshade.metrics.image_error) of each mode against the reference.

`diff_to="sphere"` only applies where the mesh is a tessellated unit sphere centred at the origin
(`unit_sphere_check`): the reference is then `polyshade.reference.raycast_sphere` of the unit sphere
with the same camera, lights and material, culled as the render culls. A mesh that is not one is
refused with the reason, unless the caller asserts it (`assume_sphere=True`).
"""
from dataclasses import dataclass

import numpy as np

from .errors import SceneError

SPHERE_TOLERANCE = 1e-3  # |distance from the origin - 1| allowed for each vertex


@dataclass
class Comparison:
    """image (H, W, 3) uint8: the grid. renders {mode: (H, W, 3) uint8}. errors {mode: ImageError}
    against the reference (empty without diff_to). reference: 'phong', 'sphere' or None. scale: heat
    scale in 8-bit units (None without diff_to). camera: the resolved camera."""

    image: np.ndarray
    renders: dict
    errors: dict
    reference: object
    scale: object
    camera: object


def unit_sphere_check(mesh, tolerance=SPHERE_TOLERANCE):
    """None when `mesh` looks like a unit sphere centred at the origin, else the reason it does not.

    Looks like one: closed, every vertex used by a face within `tolerance` of distance 1 from the
    origin, and the bounding box within 0.25 of [-1, 1] on every axis (a closed polyhedron with its
    vertices on the sphere that reaches out in every direction: an icosphere, a UV sphere).
    """
    used = mesh.vertices[np.unique(mesh.triangles)]
    radius = np.linalg.norm(used, axis=1)
    worst = int(np.argmax(np.abs(radius - 1.0)))
    if abs(radius[worst] - 1.0) > tolerance:
        return f"a vertex at {np.round(used[worst], 4).tolist()} is {radius[worst]:.4g} from the origin, not 1"
    low, high = mesh.bounds
    if np.any(low > -0.75) or np.any(high < 0.75):
        return f"its bounding box {np.round(low, 3).tolist()} .. {np.round(high, 3).tolist()} does not span the sphere"
    if not mesh.closed:
        return "it is not closed"
    return None


def sphere_reference(scene, camera):
    """(intensity (H, W, 3), coverage (H, W)) of the exact unit sphere at the origin, as `scene` lights it."""
    from .kernels.lighting import pack_lighting
    from .reference import raycast_sphere

    material, lights = pack_lighting(scene, np.asarray(camera.eye, dtype=np.float64))
    intensity, coverage = raycast_sphere((0.0, 0.0, 0.0), 1.0, camera, scene.width, scene.height, material, lights,
                                         cull=scene.cull != "none")
    background = np.asarray(scene.background, dtype=np.float64)
    intensity = np.where(coverage[..., None], intensity, background)
    return intensity, coverage


def compare(mesh, scene, modes, *, diff_to=None, assume_sphere=False, heat_scale=None, threads=None,
            title=None, progress=None):
    """Render `mesh` in each of `modes` and lay the images out side by side, labelled.

    diff_to: None, a mode (the reference is that mode's render: it must be in `modes`) or 'sphere'.
    heat_scale: the heat maps' white point in 8-bit units (default: the largest max error of the lit
    modes, at least 1; 'none' saturates).
    progress: called with each mode's name after it is rendered (for a progress display).
    """
    from .grid import Tile, compose
    from .heatmap import heat_image, legend
    from .image import quantize, srgb_encode
    from .metrics import image_error
    from .pipeline import render_frame

    if diff_to == "sphere" and not assume_sphere:
        reason = unit_sphere_check(mesh)
        if reason is not None:
            raise SceneError(f"--diff-to sphere: {mesh.path} is not a unit sphere centred at the origin ({reason}); "
                             f"give --assume-sphere to compare with the exact sphere anyway")
    if diff_to not in (None, "sphere") and diff_to not in modes:
        raise SceneError(f"--diff-to {diff_to}: the reference mode must be one of --modes ({','.join(modes)})")

    def to8(intensity):
        return quantize(srgb_encode(intensity) if scene.srgb else intensity)

    renders, coverage, camera = {}, {}, None
    for mode in modes:
        frame = render_frame(mesh, scene.with_overrides(mode=mode), threads=threads)
        renders[mode], coverage[mode], camera = to8(frame.intensity), frame.coverage, frame.camera
        if progress:
            progress(mode)
    label = {"none": "none (unlit)", "flat": "flat", "gouraud": "Gouraud", "phong": "Phong"}
    top = [Tile(renders[m], [label.get(m, m)]) for m in modes]
    if diff_to is None:
        return Comparison(compose([top], footer=[title] if title else []), renders, {}, None, None, camera)

    if diff_to == "sphere":
        ref_intensity, ref_coverage = sphere_reference(scene, camera)
        reference = to8(ref_intensity)
        top.append(Tile(reference, ["exact sphere (ray-cast)"]))
        ref_name = "exact sphere"
    else:
        reference, ref_coverage = renders[diff_to], coverage[diff_to]
        ref_name = label.get(diff_to, diff_to)
    errors = {m: image_error(renders[m], reference, coverage[m], ref_coverage) for m in modes}
    # 'none' (unlit) is far from any lit reference; it would wash the other maps out, so it only
    # sets the scale when it is the only mode compared (its map then saturates, which is honest).
    lit = [m for m in modes if m != "none"] or list(modes)
    worst = max((errors[m].max_abs for m in lit if np.isfinite(errors[m].max_abs)), default=0.0)
    scale = float(heat_scale) if heat_scale else max(1.0, worst)
    heat_row = []
    for m in modes:
        e = errors[m]
        if diff_to == m:
            caption = ["(the reference)"]
        else:
            caption = [f"MAE {e.mae:.2f}  max {e.max_abs:.0f}", f"PSNR {e.psnr:.1f} dB"]
            if e.only_image or e.only_reference:
                caption.append(f"coverage differs: {e.only_image + e.only_reference} px")
        heat_row.append(Tile(heat_image(renders[m], reference, coverage[m], ref_coverage, scale), caption))
    footer = [f"error against {ref_name}: black 0 .. white >= {scale:.0f} (8-bit units, max over R,G,B); "
              f"magenta: covered in one image only"]
    if title:
        footer.insert(0, title)
    strip = legend(min(400, len(top) * scene.width), 10)
    grid = compose([top, heat_row], footer=footer, legend=strip)
    return Comparison(grid, renders, errors, diff_to, scale, camera)
