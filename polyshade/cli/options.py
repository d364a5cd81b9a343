"""Options several commands share, defined once (as pip-tools' scripts/options.py does).

`scene_options(mode=True)` adds the flags that describe a scene (what SPEC.md's scene file holds);
`scene_from_options(opts)` pops them from a command's keyword arguments and returns the Scene:
the --scene file (or SPEC's defaults) with the flags given applied on top.
"""
import click

from ._common import MODES

# (decorator, parameter names it adds); kept in the order --help shows them.
_SCENE_FILE = click.option(
    "--scene", "scene_file", metavar="FILE",
    help="Scene file (JSON or TOML, SPEC.md); its 'mesh' is used when MODEL is not given. Options below override it.")
_MODE = click.option("--mode", type=click.Choice(MODES), help="Shading method. [default: phong]")

_SCENE_FLAGS = [
    click.option("--size", metavar="WxH", help="Image size in pixels. [default: 800x600]"),
    click.option("--light", "lights", multiple=True, metavar="SPEC",
                 help="A light, replacing the scene's lights; repeat for several. "
                      "directional:DX,DY,DZ[:R,G,B] (direction towards the light) or "
                      "point:X,Y,Z[:R,G,B][:KC,KL,KQ]. [default: directional:-1,1,1]"),
    click.option("--color", metavar="R,G,B|vertex",
                 help="Material colour, linear RGB in [0, 1] or #rrggbb; 'vertex' takes the mesh's "
                      "per-vertex colours (PLY red/green/blue, OBJ 'v x y z r g b'). [default: 0.9,0.5,0.2]"),
    click.option("--ka", type=float, help="Ambient coefficient. [default: 0.2]"),
    click.option("--kd", type=float, help="Diffuse coefficient. [default: 0.7]"),
    click.option("--ks", type=float, help="Specular coefficient. [default: 0.5]"),
    click.option("--shininess", type=float, help="Specular exponent. [default: 32]"),
    click.option("--reflection", type=click.Choice(("phong", "blinn")), help="Specular model. [default: phong]"),
    click.option("--ambient", metavar="R,G,B", help="Ambient light colour. [default: 1,1,1]"),
    click.option("--eye", metavar="X,Y,Z", help="Camera position (world space). Default: auto-framing."),
    click.option("--target", metavar="X,Y,Z", help="Point the camera looks at. [default: 0,0,0 with --eye]"),
    click.option("--up", metavar="X,Y,Z", help="Camera up direction. [default: 0,1,0]"),
    click.option("--fov", "fov_y", type=float, help="Vertical field of view in degrees. [default: 45]"),
    click.option("--near", type=float, help="Near clip plane distance."),
    click.option("--far", type=float, help="Far clip plane distance."),
    click.option("--cull", type=click.Choice(("auto", "back", "none")),
                 help="Back-face culling; auto culls closed meshes and lights open ones two-sided. [default: auto]"),
    click.option("--normals", type=click.Choice(("mean", "area", "angle", "file")),
                 help="Vertex normals: mean of face normals, area- or angle-weighted, or the file's. [default: mean]"),
    click.option("--crease-angle", type=float, metavar="DEG",
                 help="Faces meeting at more than this angle keep separate normals (sharp edges). [default: off]"),
    click.option("--screen-space", is_flag=True, default=None,
                 help="Interpolate linearly in screen space (the lecture's method) instead of perspective-correctly."),
    click.option("--background", metavar="R,G,B", help="Background colour. [default: 0,0,0]"),
    click.option("--srgb", is_flag=True, default=None, help="Apply the sRGB transfer function before quantising."),
    click.option("--wireframe", is_flag=True, default=None, help="Draw the triangles' edges over the shading."),
    click.option("--wireframe-color", metavar="R,G,B", help="Wireframe colour. [default: 1,1,1]"),
    click.option("--wireframe-width", type=float, metavar="PX", help="Wireframe line width in pixels. [default: 1]"),
]

SCENE_PARAMS = ("scene_file", "mode", "size", "lights", "color", "ka", "kd", "ks", "shininess", "reflection",
                "ambient", "eye", "target", "up", "fov_y", "near", "far", "cull", "normals", "crease_angle",
                "screen_space", "background", "srgb", "wireframe", "wireframe_color", "wireframe_width")


def scene_options(mode=True):
    """Decorator adding --scene, (--mode,) and every scene flag to a command."""
    decorators = [_SCENE_FILE] + ([_MODE] if mode else []) + _SCENE_FLAGS

    def apply(command):
        for decorator in reversed(decorators):
            command = decorator(command)
        return command

    return apply


threads_option = click.option("--threads", type=click.IntRange(min=1), help="Threads to render with. [default: all cores]")


def scene_from_options(opts):
    """Pop the scene flags out of `opts` (a command's keyword arguments) and return the Scene."""
    from ..scene import load_scene, parse_color, parse_light, parse_size, parse_vector

    values = {name: opts.pop(name, None) for name in SCENE_PARAMS}
    scene = load_scene(values["scene_file"])
    color = values["color"]
    vertex = isinstance(color, str) and color.strip().lower() == "vertex"
    overrides = {
        "mode": values["mode"], "ka": values["ka"], "kd": values["kd"], "ks": values["ks"],
        "shininess": values["shininess"], "reflection": values["reflection"], "fov_y": values["fov_y"],
        "near": values["near"], "far": values["far"], "cull": values["cull"], "normals": values["normals"],
        "crease_angle": values["crease_angle"], "srgb": values["srgb"],
        "perspective_correct": False if values["screen_space"] else None,
        "vertex_colors": True if vertex else None,
        "color": parse_color(color, key="--color") if color and not vertex else None,
        "ambient": parse_color(values["ambient"], key="--ambient") if values["ambient"] else None,
        "background": parse_color(values["background"], key="--background") if values["background"] else None,
        "eye": parse_vector(values["eye"], key="--eye") if values["eye"] else None,
        "target": parse_vector(values["target"], key="--target") if values["target"] else None,
        "up": parse_vector(values["up"], key="--up") if values["up"] else None,
        "lights": tuple(parse_light(t, key="--light") for t in values["lights"]) if values["lights"] else None,
        "wireframe": values["wireframe"],
        "wireframe_color": (parse_color(values["wireframe_color"], key="--wireframe-color")
                            if values["wireframe_color"] else None),
        "wireframe_width": values["wireframe_width"],
    }
    if values["size"]:
        overrides["width"], overrides["height"] = parse_size(values["size"], key="--size")
    return scene.with_overrides(**overrides)


def load_model(model, scene):
    """(path, Mesh) of MODEL, else the scene's mesh, else the bundled icosphere. Checks --color vertex."""
    from .. import data
    from ..errors import SceneError
    from ..mesh import load_mesh

    path = model or scene.mesh or data.default_mesh_path()
    mesh = load_mesh(path)
    if scene.vertex_colors and mesh.vertex_colors is None:
        raise SceneError(f"--color vertex: {path} has no vertex colours (PLY red/green/blue or OBJ 'v x y z r g b')")
    return path, mesh
