"""`polyshade render`: one mesh to one image (and, on request, its depth, normals and coverage)."""
import os
import sys

import click

from ._common import fail_cleanly, note_first_compile, report
from .options import scene_from_options, scene_options, threads_option


@click.command()
@click.argument("model", required=False, metavar="[MODEL]")
@click.option("-o", "--output", metavar="PATH",
              help="Output file: .png .jpg .bmp .tif, or .npy for float intensities; '-' writes PNG to "
                   "stdout. Default: the model's name with .png, in the current folder.")
@scene_options(mode=True)
@click.option("--alpha", is_flag=True, help="Write an alpha channel (255 where covered); .png, .tif or .npy.")
@click.option("--ssaa", type=click.IntRange(1, 16), metavar="N",
              help="Supersampling anti-aliasing: render N x N samples per pixel and average them "
                   "(box filter); with --alpha, edge pixels get fractional alpha. [default: 1, off]")
@click.option("--aov", "aovs", metavar="LIST",
              help="Extra outputs beside the image, comma-separated: depth (16-bit PNG, (z_ndc+1)/2 * 65535), "
                   "normal (RGB = n*0.5+0.5), coverage (8-bit mask). OUT.png gives OUT.depth.png ...; "
                   "OUT.npy gives float .npy files.")
@click.option("--dump-scene", is_flag=True,
              help="Print the effective scene (flags applied, camera resolved) as JSON on stdout and exit "
                   "without rendering; 'render --scene' of it gives the same image.")
@threads_option
@click.option("--stats", is_flag=True, help="Print triangle and pixel counts and time per stage.")
@click.option("-v", "--verbose", is_flag=True, help="Print the camera chosen (reusable in a scene file), counts and timings.")
@fail_cleanly
def render(model, output, alpha, ssaa, aovs, dump_scene, threads, stats, verbose, **opts):
    """Render MODEL (OBJ or PLY) to an image.

    Without MODEL the scene file's mesh is rendered, and without either the
    bundled icosphere. Defaults follow SPEC.md. Messages go to stderr; stdout
    only carries data (-o -, --dump-scene).

    \b
    Examples:
      polyshade render model.obj -o model.png
      polyshade render model.obj --mode gouraud --size 1280x720 --ssaa 4 -o aa.png
      polyshade render model.ply --color vertex --wireframe -o wire.png
      polyshade render model.obj --aov depth,normal -o out.png   (out.depth.png, out.normal.png)
      polyshade render model.obj -o - | display                  (PNG on stdout)
      polyshade render model.obj --eye 2,1,3 --dump-scene > s.json && polyshade render --scene s.json
    """
    import json
    import time

    from .. import image
    from ..aov import aov_path, encode_aov, parse_aovs
    from ..atomic import write_all
    from ..errors import SceneError
    from ..supersample import check_factor, render_filtered, to_output
    from ..workers import threads as threads_for_encoding

    started = time.perf_counter()
    scene = scene_from_options(opts)
    factor = ssaa or 1
    check_factor(factor, scene)
    aov_names = parse_aovs(aovs) if aovs is not None else ()
    to_stdout = output == "-"
    if to_stdout and aov_names and not dump_scene:
        raise SceneError("--aov writes files beside the output; it cannot be used with -o - (stdout)")

    if not dump_scene:
        if output is None:
            mesh_name = model or scene.mesh or _default_mesh()
            output = os.path.splitext(os.path.basename(mesh_name))[0] + ".png"
        if not to_stdout:
            image.check_writable(output)
            for name in aov_names:
                image.check_writable(aov_path(output, name))
    kind = "image" if to_stdout or dump_scene else image.output_kind(output)

    from .options import load_model

    mesh_path, mesh = load_model(model, scene)
    loaded = time.perf_counter()

    if dump_scene:
        from ..scene import resolve_camera

        camera = resolve_camera(scene.camera, *mesh.bounds)
        effective = scene.with_overrides(mesh=os.path.abspath(mesh_path), camera=camera.to_dict())
        click.echo(json.dumps(effective.to_dict(), indent=2))
        ignored = [flag for flag, given in (("--ssaa", ssaa), ("--alpha", alpha), ("--aov", aovs)) if given]
        if ignored:
            report(f"polyshade: note: {', '.join(ignored)} {'is' if len(ignored) == 1 else 'are'} not part of "
                   f"a scene; give {'it' if len(ignored) == 1 else 'them'} again when rendering the dumped scene")
        return

    note_first_compile()
    frame = render_filtered(mesh, scene, factor, threads=threads, aovs=aov_names, quantized=(kind == "image"),
                            alpha=alpha)
    rendered = time.perf_counter()
    result = to_output(frame, alpha=alpha, float_output=(kind == "float"), srgb=scene.srgb)
    if to_stdout:
        with threads_for_encoding(threads):  # the PNG encoder compresses in parallel (polyshade.png)
            data = image.encode(result, "stdout.png")
        stream = sys.stdout.buffer  # the binary side of stdout (click.get_binary_stream is deprecated)
        stream.write(data)
        stream.flush()
    else:
        with threads_for_encoding(threads):
            outputs = [(output, image.encode(result, output))]
            outputs += [(aov_path(output, name), encode_aov(name, frame, aov_path(output, name)))
                        for name in aov_names]
        write_all(outputs)
    written = time.perf_counter()

    if verbose:
        report(f"mesh: {mesh_path}: {mesh.vertices.shape[0]} vertices, {mesh.triangles.shape[0]} triangles, "
               f"{'closed' if mesh.closed else 'open'}")
        report(f"camera: {json.dumps(frame.camera.to_dict())}")
        ssaa_note = f", ssaa {factor}x{factor}" if factor > 1 else ""
        report(f"image: {output} ({scene.width}x{scene.height}, {scene.mode}{ssaa_note})")
        for name in aov_names:
            report(f"aov: {aov_path(output, name)}")
        report(f"time: load {loaded - started:.3f} s, render {rendered - loaded:.3f} s, "
               f"write {written - rendered:.3f} s")
    if stats or verbose:
        counts = {k: v for k, v in frame.stats.items() if k != "seconds"}
        report("stats: " + ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                                     for k, v in counts.items()))
        report("stages (s): " + ", ".join(f"{k} {v:.4f}" for k, v in frame.stats["seconds"].items()))


def _default_mesh():
    from .. import data

    return data.default_mesh_path()
