"""`polyshade render`: one mesh to one image."""
import os

import click

from ._common import MODES, fail_cleanly, report


@click.command()
@click.argument("model", required=False, metavar="[MODEL]")
@click.option("-o", "--output", metavar="PATH",
              help="Output file: .png .jpg .bmp .tif, or .npy for float intensities. "
                   "Default: the model's name with .png, in the current folder.")
@click.option("--scene", "scene_file", metavar="FILE",
              help="Scene file (JSON or TOML, SPEC.md); its 'mesh' is used when MODEL is not given. "
                   "Options below override it.")
@click.option("--mode", type=click.Choice(MODES), help="Shading method. [default: phong]")
@click.option("--size", metavar="WxH", help="Image size in pixels. [default: 800x600]")
@click.option("--light", "lights", multiple=True, metavar="SPEC",
              help="A light, replacing the scene's lights; repeat for several. "
                   "directional:DX,DY,DZ[:R,G,B] (direction towards the light) or "
                   "point:X,Y,Z[:R,G,B][:KC,KL,KQ]. [default: directional:-1,1,1]")
@click.option("--color", metavar="R,G,B", help="Material colour, linear RGB in [0, 1] or #rrggbb. [default: 0.9,0.5,0.2]")
@click.option("--ka", type=float, help="Ambient coefficient. [default: 0.2]")
@click.option("--kd", type=float, help="Diffuse coefficient. [default: 0.7]")
@click.option("--ks", type=float, help="Specular coefficient. [default: 0.5]")
@click.option("--shininess", type=float, help="Specular exponent. [default: 32]")
@click.option("--reflection", type=click.Choice(("phong", "blinn")), help="Specular model. [default: phong]")
@click.option("--ambient", metavar="R,G,B", help="Ambient light colour. [default: 1,1,1]")
@click.option("--eye", metavar="X,Y,Z", help="Camera position (world space). Default: auto-framing.")
@click.option("--target", metavar="X,Y,Z", help="Point the camera looks at. [default: 0,0,0 with --eye]")
@click.option("--up", metavar="X,Y,Z", help="Camera up direction. [default: 0,1,0]")
@click.option("--fov", "fov_y", type=float, help="Vertical field of view in degrees. [default: 45]")
@click.option("--near", type=float, help="Near clip plane distance.")
@click.option("--far", type=float, help="Far clip plane distance.")
@click.option("--cull", type=click.Choice(("auto", "back", "none")),
              help="Back-face culling; auto culls closed meshes and lights open ones two-sided. [default: auto]")
@click.option("--normals", type=click.Choice(("mean", "area", "angle", "file")),
              help="Vertex normals: mean of face normals, area- or angle-weighted, or the file's. [default: mean]")
@click.option("--crease-angle", type=float, metavar="DEG",
              help="Faces meeting at more than this angle keep separate normals (sharp edges). [default: off]")
@click.option("--screen-space", is_flag=True, default=None,
              help="Interpolate linearly in screen space (the lecture's method) instead of perspective-correctly.")
@click.option("--background", metavar="R,G,B", help="Background colour. [default: 0,0,0]")
@click.option("--srgb", is_flag=True, default=None, help="Apply the sRGB transfer function before quantising.")
@click.option("--alpha", is_flag=True, help="Write an alpha channel (255 where covered); .png, .tif or .npy.")
@click.option("--threads", type=click.IntRange(min=1), help="Threads to render with. [default: all cores]")
@click.option("--stats", is_flag=True, help="Print triangle and pixel counts and time per stage.")
@click.option("-v", "--verbose", is_flag=True, help="Print the camera chosen (reusable in a scene file), counts and timings.")
@fail_cleanly
def render(model, output, scene_file, mode, size, lights, color, ka, kd, ks, shininess, reflection,
           ambient, eye, target, up, fov_y, near, far, cull, normals, crease_angle, screen_space,
           background, srgb, alpha, threads, stats, verbose):
    """Render MODEL (OBJ or PLY) to an image.

    Without MODEL the scene file's mesh is rendered, and without either the
    bundled icosphere. Defaults follow SPEC.md.
    """
    import json
    import time

    from .. import data, image, pipeline
    from ..mesh import load_mesh
    from ..scene import load_scene, parse_color, parse_light, parse_size, parse_vector

    started = time.perf_counter()
    scene = load_scene(scene_file)
    overrides = {
        "mode": mode, "ka": ka, "kd": kd, "ks": ks, "shininess": shininess, "reflection": reflection,
        "fov_y": fov_y, "near": near, "far": far, "cull": cull, "normals": normals,
        "crease_angle": crease_angle, "srgb": srgb,
        "perspective_correct": False if screen_space else None,
        "color": parse_color(color, key="--color") if color else None,
        "ambient": parse_color(ambient, key="--ambient") if ambient else None,
        "background": parse_color(background, key="--background") if background else None,
        "eye": parse_vector(eye, key="--eye") if eye else None,
        "target": parse_vector(target, key="--target") if target else None,
        "up": parse_vector(up, key="--up") if up else None,
        "lights": tuple(parse_light(text, key="--light") for text in lights) if lights else None,
    }
    if size:
        overrides["width"], overrides["height"] = parse_size(size, key="--size")
    scene = scene.with_overrides(**overrides)

    mesh_path = model or scene.mesh or data.default_mesh_path()
    if output is None:
        output = os.path.splitext(os.path.basename(mesh_path))[0] + ".png"
    image.check_writable(output)
    kind = image.output_kind(output)

    mesh = load_mesh(mesh_path)
    loaded = time.perf_counter()
    frame = pipeline.render_frame(mesh, scene, threads=threads)
    rendered = time.perf_counter()
    result = image.to_output(frame.intensity, frame.coverage, alpha=alpha,
                             float_output=(kind == "float"), srgb=scene.srgb)
    image.write_image(output, result)
    written = time.perf_counter()

    if verbose:
        report(f"mesh: {mesh_path}: {mesh.vertices.shape[0]} vertices, {mesh.triangles.shape[0]} triangles, "
                f"{'closed' if mesh.closed else 'open'}")
        report(f"camera: {json.dumps(frame.camera.to_dict())}")
        report(f"image: {output} ({scene.width}x{scene.height}, {scene.mode})")
        report(f"time: load {loaded - started:.3f} s, render {rendered - loaded:.3f} s, "
                f"write {written - rendered:.3f} s")
    if stats or verbose:
        counts = {k: v for k, v in frame.stats.items() if k != "seconds"}
        report("stats: " + ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                                      for k, v in counts.items()))
        report("stages (s): " + ", ".join(f"{k} {v:.4f}" for k, v in frame.stats["seconds"].items()))
