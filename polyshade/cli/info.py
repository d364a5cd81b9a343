"""`polyshade info`: what a mesh file holds, and the camera auto-framing would choose."""
import click

from ._common import fail_cleanly


@click.command()
@click.argument("model", required=False, metavar="[MODEL]")
@click.option("--scene", "scene_file", metavar="FILE",
              help="Scene file: its mesh when MODEL is not given, and its camera for the camera line.")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as one JSON object (for scripts).")
@fail_cleanly
def info(model, scene_file, as_json):
    """Describe MODEL (OBJ or PLY): counts, polygons by size, bounding box,
    watertightness, winding, degenerate and duplicate faces, file normals and
    the camera auto-framing would choose (or the scene's camera).

    Triangles are the faces after fan triangulation; topology is judged with
    vertices at equal positions welded, as the renderer does.

    \b
    Examples:
      polyshade info meshes/cube.obj
      polyshade info scan.ply --json | jq .watertight
    """
    import json

    from ..meshinfo import format_report, mesh_report
    from ..scene import load_scene
    from .options import load_model

    scene = load_scene(scene_file)
    _, mesh = load_model(model, scene)
    report = mesh_report(mesh, scene)
    click.echo(json.dumps(report, indent=2) if as_json else format_report(report))
