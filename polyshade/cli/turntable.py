"""`polyshade turntable`: the mesh turning about the vertical axis, as a .gif or .mp4."""
import click

from ._common import fail_cleanly, note_first_compile, report, resume_garbage_collection
from .options import scene_from_options, scene_options, threads_option


@click.command()
@click.argument("model", required=False, metavar="[MODEL]")
@click.option("-o", "--output", metavar="PATH", default="turntable.gif", show_default=True,
              help="The animation: .gif, or .mp4 (needs imageio's ffmpeg plugin: pip install 'polyshade[video]').")
@click.option("--frames", type=click.IntRange(1, 3600), default=36, show_default=True, help="Number of frames.")
@click.option("--degrees", type=float, default=360.0, show_default=True,
              help="How far the model turns over the whole animation (frame k is at degrees*k/frames).")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True, max=100), default=20.0, show_default=True,
              help="Frames per second.")
@click.option("--world-lights", is_flag=True,
              help="Keep the lights fixed in the world (the camera orbits); by default they turn with the camera.")
@click.option("--ssaa", type=click.IntRange(1, 16), default=1, metavar="N", help="Supersampling, as in render. [default: 1]")
@scene_options(mode=True)
@threads_option
@click.option("--progress/--no-progress", default=None,
              help="Show a progress bar on stderr. [default: when stderr is a terminal]")
@click.option("-v", "--verbose", is_flag=True, help="Print the first frame's camera and the timing.")
@fail_cleanly
def turntable(model, output, frames, degrees, fps, world_lights, ssaa, threads, progress, verbose, **opts):
    """Render MODEL turning once about the vertical axis through the target.

    The camera (auto-framed unless given) orbits the axis along its up
    vector (+y by default) through its target, so the model appears to turn
    counter-clockwise seen from above. The mesh is loaded and prepared once
    and the kernels compile once, so each frame costs only its render.
    Each frame is --size (here 320x240 unless a scene file is given).

    \b
    Examples:
      polyshade turntable meshes/torus.obj --eye 0,2,4 -o spin.gif
      polyshade turntable model.obj --frames 90 --fps 30 --ssaa 2 -o spin.mp4
      polyshade turntable model.obj --degrees 90 --frames 10 --world-lights -o quarter.gif
    """
    import json
    import sys
    import time

    from ..turntable import check_output, encode_animation, render_turntable
    from .options import load_model
    from ..supersample import check_factor

    if opts.get("size") is None and opts.get("scene_file") is None:
        opts["size"] = "320x240"
    scene = scene_from_options(opts)
    check_factor(ssaa, scene)
    check_output(output)
    path, mesh = load_model(model, scene)
    note_first_compile()
    resume_garbage_collection()
    started = time.perf_counter()
    show = sys.stderr.isatty() if progress is None else progress
    if show:
        with click.progressbar(length=frames, label="turntable", file=sys.stderr,
                               show_eta=True, show_pos=True) as bar:
            images = render_turntable(mesh, scene, frames, degrees=degrees, world_lights=world_lights, ssaa=ssaa,
                                      threads=threads, progress=lambda: bar.update(1))
    else:
        images = render_turntable(mesh, scene, frames, degrees=degrees, world_lights=world_lights, ssaa=ssaa,
                                  threads=threads)
    encode_animation(images, output, fps)
    if verbose:
        from ..scene import resolve_camera

        report(f"camera: {json.dumps(resolve_camera(scene.camera, *mesh.bounds).to_dict())}")
        report(f"animation: {output} ({frames} frames of {scene.width}x{scene.height}, {fps:g} fps, "
               f"{time.perf_counter() - started:.2f} s)")
