"""`polyshade compare`: the shading methods side by side, labelled, with optional error heat maps."""
import click

from ._common import MODES, fail_cleanly, note_first_compile, report
from .options import scene_from_options, scene_options, threads_option


def _modes(ctx, param, value):
    if value is None:
        return MODES
    modes = tuple(dict.fromkeys(m.strip().lower() for m in value.split(",") if m.strip()))
    bad = [m for m in modes if m not in MODES]
    if bad or not modes:
        raise click.BadParameter(f"choose from {','.join(MODES)}, got {value!r}")
    return modes


@click.command()
@click.argument("model", required=False, metavar="[MODEL]")
@click.option("-o", "--output", metavar="PATH", default="compare.png", show_default=True,
              help="The grid image (.png .jpg .bmp .tif).")
@click.option("--modes", callback=_modes, metavar="LIST", help="Comma-separated modes, in order. [default: none,flat,gouraud,phong]")
@click.option("--diff-to", type=click.Choice(MODES + ("sphere",)), metavar="MODE|sphere",
              help="Add a row of error heat maps against this mode's render, or against the exact "
                   "ray-cast sphere ('sphere': only for a unit sphere centred at the origin).")
@click.option("--assume-sphere", is_flag=True,
              help="With --diff-to sphere: compare even though MODEL does not look like a unit sphere at the origin.")
@click.option("--heat-scale", type=click.FloatRange(min=0, min_open=True), metavar="UNITS",
              help="Error (8-bit units) shown white in the heat maps. [default: the largest error of the lit modes]")
@scene_options(mode=False)
@threads_option
@click.option("-v", "--verbose", is_flag=True, help="Print the camera and each mode's error figures.")
@fail_cleanly
def compare(model, output, modes, diff_to, assume_sphere, heat_scale, threads, verbose, **opts):
    """Render MODEL with each shading method side by side, labelled.

    Each tile is --size (here 240x240 unless a scene file is given). With --diff-to, a second row
    shows where each mode differs from the reference (heat: black 0 .. white
    the largest error) with SPEC.md's error figures under each; the figures
    are printed on stdout too.

    \b
    Examples:
      polyshade compare meshes/torus.obj -o grid.png
      polyshade compare model.obj --modes flat,phong --size 320x240 -o two.png
      polyshade compare meshes/icosphere2.obj --diff-to sphere -o errors.png
      polyshade compare model.obj --diff-to phong --heat-scale 32 -o vs_phong.png
    """
    import json
    import os

    from .. import image
    from ..compare import compare as compare_modes
    from ..errors import SceneError
    from .options import load_model

    if assume_sphere and diff_to != "sphere":
        raise SceneError("--assume-sphere only applies with --diff-to sphere")
    if heat_scale is not None and diff_to is None:
        raise SceneError("--heat-scale only applies with --diff-to")
    if opts.get("size") is None:
        opts["size"] = "240x240" if opts.get("scene_file") is None else None
    scene = scene_from_options(opts)
    image.check_writable(output)
    path, mesh = load_model(model, scene)
    note_first_compile()
    result = compare_modes(mesh, scene, modes, diff_to=diff_to, assume_sphere=assume_sphere,
                           heat_scale=heat_scale, threads=threads, title=os.path.basename(path))
    image.write_image(output, result.image)
    for mode, error in result.errors.items():
        if mode != diff_to:
            click.echo(f"{mode}: {error.summary()}")
    if verbose:
        report(f"camera: {json.dumps(result.camera.to_dict())}")
        report(f"image: {output} ({result.image.shape[1]}x{result.image.shape[0]}, modes {','.join(modes)})")
