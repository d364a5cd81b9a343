"""The command line: every option of `polyshade render`, --help/--version, and the bad-input table.

Most runs go through click's CliRunner (stdout and stderr kept apart, as click 8.2+ always does);
a few run the installed `polyshade` console script and `python -m polyshade` as real processes.
Images are small (64x48 and so on) so that the whole file runs in well under a minute.
"""
import json
import os
import shutil
import subprocess
import sys
import textwrap
import traceback
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from click.testing import CliRunner

from polyshade import __version__
from polyshade.cli import main
from polyshade.image import quantize, srgb_encode

REPO = Path(__file__).resolve().parents[1]
MESHES = REPO / "meshes"
SPHERE = MESHES / "icosphere2.obj"  # 320 triangles, unit sphere
CUBE = MESHES / "cube.obj"  # edge 2, centred at the origin
DEFAULT_COLOR = quantize(np.array([0.9, 0.5, 0.2]))  # (230, 128, 51)
SMALL = ["--size", "64x48"]


# ---------------------------------------------------------------------------------------------
# Helpers


def _describe(result, args):
    text = (f"polyshade {' '.join(args)}\nexit code {result.exit_code}\n"
            f"--- stdout ---\n{result.stdout}\n--- stderr ---\n{result.stderr}")
    if result.exc_info is not None and not isinstance(result.exception, SystemExit):
        text += "\n--- exception ---\n" + "".join(traceback.format_exception(*result.exc_info))
    return text


def cli(*args, expect=0):
    """Run `polyshade ARGS` in-process; fail with stdout, stderr and any traceback on an unexpected exit."""
    args = [str(a) for a in args]
    result = CliRunner().invoke(main, args)
    if result.exit_code != expect:
        pytest.fail(f"unexpected exit code (expected {expect})\n" + _describe(result, args))
    return result


def read(path):
    path = Path(path)
    if path.suffix == ".npy":
        return np.load(path)
    return iio.imread(path, plugin="pillow" if path.suffix in (".tif", ".tiff") else None)


def render(out, *args, mesh=SPHERE):
    """`polyshade render MESH ARGS -o OUT` (mesh=None: no MODEL argument); returns the image read back."""
    model = [] if mesh is None else [mesh]
    cli("render", *model, *args, "-o", out)
    return read(out)


def colours(rgb):
    return {tuple(int(c) for c in p) for p in rgb.reshape(-1, rgb.shape[-1])}


def coverage(rgba):
    alpha = rgba[..., 3]
    assert set(np.unique(alpha).tolist()) <= {0, 255}
    return alpha == 255


# ---------------------------------------------------------------------------------------------
# Basic runs, --help, --version


def test_default_render_writes_png(tmp_path):
    image = render(tmp_path / "out.png", *SMALL)
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    assert image.any() and not image.all()  # something drawn, and background around it


def test_help_lists_every_option():
    result = cli("render", "--help")
    assert result.stderr == ""
    for option in ("--output", "--scene", "--mode", "--size", "--light", "--color", "--ka", "--kd", "--ks",
                   "--shininess", "--reflection", "--ambient", "--eye", "--target", "--up", "--fov", "--near",
                   "--far", "--cull", "--normals", "--crease-angle", "--screen-space", "--background", "--srgb",
                   "--alpha", "--threads", "--stats", "--verbose", "MODEL"):
        assert option in result.stdout, option
    top = cli("--help")
    assert "render" in top.stdout and "Usage" in top.stdout
    assert cli("-h").stdout == top.stdout


@pytest.mark.parametrize("flag", ["--version", "-V"])
def test_version(flag):
    result = cli(flag)
    assert result.stdout.strip() == f"polyshade, version {__version__}"
    assert result.stderr == ""


# ---------------------------------------------------------------------------------------------
# Each option of `render`


def test_mode_none_gives_exactly_two_colours(tmp_path):
    image = render(tmp_path / "out.png", *SMALL, "--mode", "none")
    assert colours(image) == {(0, 0, 0), tuple(DEFAULT_COLOR)}


def test_modes_differ_with_the_same_coverage(tmp_path):
    images = {mode: render(tmp_path / f"{mode}.png", *SMALL, "--mode", mode, "--alpha")
              for mode in ("none", "flat", "gouraud", "phong")}
    cover = coverage(images["none"])
    assert 200 < cover.sum() < cover.size
    for mode, image in images.items():
        assert np.array_equal(coverage(image), cover), mode
    modes = list(images)
    for i, a in enumerate(modes):
        for b in modes[i + 1:]:
            assert not np.array_equal(images[a], images[b]), (a, b)
    # Flat shading gives one colour per face: far fewer colours than smooth shading.
    assert len(colours(images["flat"][..., :3])) < len(colours(images["phong"][..., :3]))


@pytest.mark.parametrize("size, shape", [("64x48", (48, 64, 3)), ("17X5", (5, 17, 3)), ("1x1", (1, 1, 3))])
def test_size_gives_the_shape(tmp_path, size, shape):
    assert render(tmp_path / "out.png", "--size", size).shape == shape


@pytest.mark.parametrize("text, rgb", [("0.2,0.4,0.6", (51, 102, 153)), ("#ff8000", (255, 128, 0))])
def test_background_colours_uncovered_pixels(tmp_path, text, rgb):
    image = render(tmp_path / "out.png", *SMALL, "--background", text, "--alpha")
    cover = coverage(image)
    assert (~cover).sum() > 1000
    assert colours(image[~cover][:, :3]) == {rgb}
    assert rgb not in colours(image[cover][:, :3])


@pytest.mark.parametrize("ext", [".png", ".tif"])
def test_alpha_is_255_where_covered(tmp_path, ext):
    rgba = render(tmp_path / f"a{ext}", *SMALL, "--alpha")
    rgb = render(tmp_path / "b.png", *SMALL)
    assert rgba.shape == (48, 64, 4) and rgba.dtype == np.uint8
    cover = coverage(rgba)
    assert 0 < cover.sum() < cover.size
    assert np.array_equal(rgba[..., :3], rgb)
    assert (rgb[~cover] == 0).all()  # uncovered: the (black) background


def test_npy_gives_float_intensities(tmp_path):
    values = render(tmp_path / "out.npy", *SMALL)
    image = render(tmp_path / "out.png", *SMALL)
    assert values.shape == (48, 64, 3) and values.dtype == np.float64
    assert np.array_equal(quantize(values), image)
    with_alpha = render(tmp_path / "alpha.npy", *SMALL, "--alpha")
    assert with_alpha.shape == (48, 64, 4)
    assert set(np.unique(with_alpha[..., 3]).tolist()) == {0.0, 1.0}
    assert np.array_equal(with_alpha[..., :3], values)
    # Unclamped: an ambient coefficient of 3 gives intensities above 1 (and 255 in the PNG).
    bright = render(tmp_path / "bright.npy", *SMALL, "--ka", "3")
    assert bright.max() > 1.5
    assert quantize(bright).max() == 255


def test_two_lights(tmp_path):
    eye = ["--eye", "0,0,4"]
    left = render(tmp_path / "l.png", *SMALL, *eye, "--light", "directional:-1,0,0.3").astype(float)
    both = render(tmp_path / "lr.png", *SMALL, *eye, "--light", "directional:-1,0,0.3",
                  "--light", "directional:1,0,0.3").astype(float)
    half = left.shape[1] // 2
    assert left[:, :half].mean() > 2 * left[:, half:].mean()  # lit from the left only
    assert both[:, half:].mean() > 2 * left[:, half:].mean()  # the second light lights the right
    assert both[:, :half].mean() >= left[:, :half].mean()
    # Left-right symmetric lights on a sphere centred in the view: a nearly mirror-symmetric image.
    assert np.abs(both - both[:, ::-1]).mean() < 3


def test_point_light_with_colour_and_attenuation(tmp_path):
    # A red light adds only red: green and blue stay at the ambient term ka * ambient * colour.
    image = render(tmp_path / "out.png", *SMALL, "--alpha", "--light", "point:0,0,5:1,0,0:1,0,0.1")
    lit = image[coverage(image)]
    ambient = quantize(0.2 * np.array([0.9, 0.5, 0.2]))
    assert (lit[:, 1] == ambient[1]).all() and (lit[:, 2] == ambient[2]).all()
    assert lit[:, 0].max() > ambient[0] + 50
    # Empty colour (white) before an attenuation is accepted, and attenuation dims the light.
    near = render(tmp_path / "near.png", *SMALL, "--light", "point:0,0,5").astype(float)
    dim = render(tmp_path / "dim.png", *SMALL, "--light", "point:0,0,5::1,0,0.5").astype(float)
    assert dim.sum() < near.sum()


@pytest.mark.parametrize("text, rgb", [("0,1,0", (0, 255, 0)), ("#336699", (0x33, 0x66, 0x99))])
def test_color(tmp_path, text, rgb):
    image = render(tmp_path / "out.png", *SMALL, "--mode", "none", "--color", text)
    assert colours(image) == {(0, 0, 0), rgb}


def test_ka_and_ambient(tmp_path):
    color = np.array([0.9, 0.5, 0.2])
    only_ambient = render(tmp_path / "a.png", *SMALL, "--ka", "1", "--kd", "0", "--ks", "0")
    assert colours(only_ambient) == {(0, 0, 0), tuple(quantize(color))}
    half = render(tmp_path / "b.png", *SMALL, "--ka", "1", "--kd", "0", "--ks", "0", "--ambient", "0.5,0.5,0.5")
    assert colours(half) == {(0, 0, 0), tuple(quantize(0.5 * color))}


def test_kd(tmp_path):
    full = render(tmp_path / "a.png", *SMALL, "--ka", "0", "--ks", "0", "--kd", "1").astype(int)
    half = render(tmp_path / "b.png", *SMALL, "--ka", "0", "--ks", "0", "--kd", "0.5").astype(int)
    # Diffuse only: the brightest pixel faces the light nearly head-on, I close to kd * colour.
    assert 215 <= full[..., 0].max() <= 230
    assert 105 <= half[..., 0].max() <= 115
    assert np.abs(full - 2 * half).max() <= 2


def test_ks(tmp_path):
    matte = render(tmp_path / "a.png", *SMALL, "--ks", "0")
    shiny = render(tmp_path / "b.png", *SMALL, "--ks", "1")
    # Without specular, blue never exceeds (ka + kd) * 0.2 * 255; a white highlight makes it large.
    assert matte[..., 2].max() <= quantize(np.array(0.9 * 0.2))
    assert shiny[..., 2].max() > 150


def test_shininess(tmp_path):
    def highlight_pixels(value):
        image = render(tmp_path / f"s{value}.png", "--size", "96x96", "--shininess", value)
        return int((image[..., 2] > 100).sum())

    broad, narrow = highlight_pixels("4"), highlight_pixels("128")
    assert broad > 2 * narrow > 0


def test_reflection(tmp_path):
    phong = render(tmp_path / "p.png", *SMALL, "--reflection", "phong")
    blinn = render(tmp_path / "b.png", *SMALL, "--reflection", "blinn")
    assert not np.array_equal(phong, blinn)
    # The reflection model only changes the specular term.
    phong0 = render(tmp_path / "p0.png", *SMALL, "--reflection", "phong", "--ks", "0")
    blinn0 = render(tmp_path / "b0.png", *SMALL, "--reflection", "blinn", "--ks", "0")
    assert np.array_equal(phong0, blinn0)


def _centroid(mask):
    rows, cols = np.nonzero(mask)
    return cols.mean() + 0.5, rows.mean() + 0.5


def test_eye_and_target(tmp_path):
    centred = coverage(render(tmp_path / "a.png", *SMALL, "--alpha", "--eye", "0,0,4", "--target", "0,0,0"))
    x, y = _centroid(centred)
    assert abs(x - 32) < 0.5 and abs(y - 24) < 0.5
    # Looking to the right of the sphere moves it to the left of the image; looking up moves it down.
    right = coverage(render(tmp_path / "b.png", *SMALL, "--alpha", "--eye", "0,0,4", "--target", "1,0,0"))
    assert _centroid(right)[0] < 20
    up = coverage(render(tmp_path / "c.png", *SMALL, "--alpha", "--eye", "0,0,4", "--target", "0,0.8,0"))
    assert _centroid(up)[1] > 30
    # A closer eye makes the sphere bigger.
    close = coverage(render(tmp_path / "d.png", *SMALL, "--alpha", "--eye", "0,0,3"))
    assert close.sum() > 1.5 * centred.sum()


def test_up(tmp_path):
    upright = render(tmp_path / "a.png", *SMALL, "--eye", "0,0,4", "--up", "0,1,0").astype(int)
    upside_down = render(tmp_path / "b.png", *SMALL, "--eye", "0,0,4", "--up", "0,-1,0").astype(int)
    # Turning the camera upside down turns the image by 180 degrees (pixel centres are symmetric).
    assert not np.array_equal(upright, upside_down)
    assert np.abs(upright - upside_down[::-1, ::-1]).mean() < 0.5
    # The highlight (light from the upper left) is in the upper left of the upright image.
    rows, cols = np.nonzero(upright[..., 2] > 100)
    assert rows.mean() < 24 and cols.mean() < 32


def test_fov(tmp_path):
    wide = coverage(render(tmp_path / "a.png", *SMALL, "--alpha", "--eye", "0,0,4", "--fov", "60"))
    narrow = coverage(render(tmp_path / "b.png", *SMALL, "--alpha", "--eye", "0,0,4", "--fov", "30"))
    assert narrow.sum() > 3 * wide.sum()


def test_near_and_far(tmp_path):
    eye = ["--alpha", "--eye", "0,0,3"]
    full = coverage(render(tmp_path / "full.png", *SMALL, *eye))
    # The near plane at 2.5 cuts off the sphere's front cap (z > 0.5); with back faces culled, the
    # hole shows the background, without culling the inside of the sphere fills it.
    hole = coverage(render(tmp_path / "hole.png", *SMALL, *eye, "--near", "2.5", "--cull", "back"))
    inside = coverage(render(tmp_path / "inside.png", *SMALL, *eye, "--near", "2.5", "--cull", "none"))
    assert hole.sum() < 0.6 * full.sum()
    assert not hole[24, 32] and inside[24, 32]
    assert abs(int(inside.sum()) - int(full.sum())) <= 0.02 * full.sum()
    # The far plane at 2.2 keeps only the front cap z > 0.8.
    cap = coverage(render(tmp_path / "cap.png", *SMALL, *eye, "--far", "2.2"))
    assert cap[24, 32] and cap.sum() < 0.8 * full.sum()
    assert not (cap & hole).any()


def test_cull(tmp_path):
    # From the centre of the closed sphere every face is a back face.
    inside = ["--alpha", "--eye", "0,0,0", "--target", "0,0,-1"]
    assert not coverage(render(tmp_path / "auto.png", *SMALL, *inside, "--cull", "auto")).any()
    assert not coverage(render(tmp_path / "back.png", *SMALL, *inside, "--cull", "back")).any()
    assert coverage(render(tmp_path / "none.png", *SMALL, *inside, "--cull", "none")).all()


def _write_obj_with_normals(path, normal):
    """The unit icosahedron with every vertex normal (vn) set to `normal`."""
    from polyshade.primitives import icosphere

    vertices, triangles = icosphere(1)
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines.append("vn {} {} {}".format(*normal))
    lines += [f"f {a + 1}//1 {b + 1}//1 {c + 1}//1" for a, b, c in triangles]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_normals(tmp_path):
    gouraud = [*SMALL, "--mode", "gouraud", "--eye", "2.5,2,3"]
    images = {n: render(tmp_path / f"{n}.png", *gouraud, "--normals", n, mesh=CUBE) for n in ("mean", "area", "angle")}
    # On the cube, each corner has 1 or 2 triangles of each of its 3 faces: the mean and the
    # angle-weighted normal differ there.
    assert not np.array_equal(images["mean"], images["angle"])
    # file: the OBJ's vn. All vertex normals +z: Gouraud lights every vertex the same.
    mesh = _write_obj_with_normals(tmp_path / "vn.obj", (0, 0, 1))
    image = render(tmp_path / "file.png", *SMALL, "--mode", "gouraud", "--normals", "file", mesh=mesh)
    assert len(colours(image)) == 2
    assert len(colours(render(tmp_path / "mean2.png", *SMALL, "--mode", "gouraud", mesh=mesh))) > 10


def test_crease_angle(tmp_path):
    args = [*SMALL, "--mode", "gouraud", "--ks", "0", "--eye", "2.5,2,3"]
    smooth = render(tmp_path / "smooth.png", *args, mesh=CUBE)
    sharp = render(tmp_path / "sharp.png", *args, "--crease-angle", "30", mesh=CUBE)
    # With the crease, each face has its own face normal: 3 visible faces of uniform colour
    # (allowing a stray value from rounding); without it the averaged normals shade gradients.
    assert len(colours(sharp)) <= 6
    assert len(colours(smooth)) > 30


def test_screen_space(tmp_path):
    args = [*SMALL, "--alpha", "--eye", "1.6,1.2,2.2", "--fov", "70"]
    correct = render(tmp_path / "pc.png", *args, mesh=CUBE)
    screen = render(tmp_path / "ss.png", *args, "--screen-space", mesh=CUBE)
    assert np.array_equal(coverage(correct), coverage(screen))
    assert np.abs(correct.astype(int) - screen.astype(int)).max() > 3


def test_srgb_brightens_mid_tones(tmp_path):
    args = [*SMALL, "--mode", "none", "--color", "0.5,0.5,0.5"]
    linear = render(tmp_path / "lin.png", *args)
    srgb = render(tmp_path / "srgb.png", *args, "--srgb")
    assert colours(linear) == {(0, 0, 0), (128, 128, 128)}
    level = int(quantize(srgb_encode(np.array(0.5))))
    assert level == 188
    assert colours(srgb) == {(0, 0, 0), (level,) * 3}


def test_threads_give_identical_images(tmp_path):
    args = ["--size", "96x72", "--mode", "phong"]
    one = tmp_path / "t1.png"
    two = tmp_path / "t2.png"
    render(one, *args, "--threads", "1")
    render(two, *args, "--threads", "2")
    assert one.read_bytes() == two.read_bytes()
    render(tmp_path / "t1.npy", *args, "--threads", "1")
    render(tmp_path / "t2.npy", *args, "--threads", "2")
    assert np.array_equal(read(tmp_path / "t1.npy"), read(tmp_path / "t2.npy"))


def test_stats_go_to_stderr(tmp_path):
    result = cli("render", SPHERE, *SMALL, "--stats", "-o", tmp_path / "out.png")
    assert result.stdout == ""
    assert "stats:" in result.stderr and "triangles_in 320" in result.stderr
    assert "stages (s):" in result.stderr
    assert "camera:" not in result.stderr


def test_verbose_goes_to_stderr_and_its_camera_repeats_the_run(tmp_path):
    out = tmp_path / "out.png"
    result = cli("render", SPHERE, *SMALL, "-v", "-o", out)
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert any(line.startswith("mesh:") and "320 triangles" in line and "closed" in line for line in lines)
    assert any(line.startswith("stats:") for line in lines)
    camera_line = next(line for line in lines if line.startswith("camera:"))
    camera = json.loads(camera_line[len("camera:"):])
    assert set(camera) == {"eye", "target", "up", "fov_y", "near", "far"}
    # The printed camera, put in a scene file, renders the same image.
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps({"mesh": str(SPHERE), "width": 64, "height": 48, "camera": camera}))
    again = render(tmp_path / "again.png", "--scene", scene, mesh=None)
    assert np.array_equal(read(out), again)


def _scene_folder(tmp_path):
    """scenes/models/ico.obj next to where the scene files go (scenes/)."""
    folder = tmp_path / "scenes"
    (folder / "models").mkdir(parents=True)
    shutil.copy(SPHERE, folder / "models" / "ico.obj")
    return folder


SCENE_JSON = {"mesh": "models/ico.obj", "width": 40, "height": 30, "mode": "none",
              "material": {"color": [0, 0, 1]}, "background": [0.2, 0.2, 0.2]}
SCENE_TOML = """\
mesh = "models/ico.obj"
width = 40
height = 30
mode = "none"
background = [0.2, 0.2, 0.2]

[material]
color = [0, 0, 1]
"""


@pytest.mark.parametrize("kind", ["json", "toml"])
def test_scene_file_mesh_is_relative_to_the_scene(tmp_path, monkeypatch, kind):
    folder = _scene_folder(tmp_path)
    scene = folder / f"scene.{kind}"
    scene.write_text(json.dumps(SCENE_JSON) if kind == "json" else SCENE_TOML)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the mesh is found next to the scene file, not in the cwd
    image = render(elsewhere / "out.png", "--scene", scene, mesh=None)
    assert image.shape == (30, 40, 3)
    assert colours(image) == {(51, 51, 51), (0, 0, 255)}
    # Without -o: the mesh's name with .png, in the current folder.
    cli("render", "--scene", scene)
    assert read(elsewhere / "ico.png").shape == (30, 40, 3)


def test_flags_override_the_scene(tmp_path):
    folder = _scene_folder(tmp_path)
    scene = folder / "scene.json"
    scene.write_text(json.dumps(SCENE_JSON))
    image = render(tmp_path / "out.png", "--scene", scene, *SMALL, "--color", "1,0,0",
                   "--background", "0,0,0", mesh=None)
    assert image.shape == (48, 64, 3)
    assert colours(image) == {(0, 0, 0), (255, 0, 0)}
    # MODEL given on the command line replaces the scene's mesh.
    cube = render(tmp_path / "cube.png", "--scene", scene, "--eye", "3,3,3", mesh=CUBE)
    ico = render(tmp_path / "ico.png", "--scene", scene, "--eye", "3,3,3", mesh=None)
    assert not np.array_equal(cube, ico)
    # A flag overrides a scene's mode.
    phong = render(tmp_path / "phong.png", "--scene", scene, "--mode", "phong", mesh=None)
    assert len(colours(phong)) > 20


def test_default_mesh_without_model_or_scene_mesh(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cli("render", *SMALL)
    image = read(tmp_path / "icosphere3.png")  # the bundled icosphere, named after it
    assert image.shape == (48, 64, 3) and image.any()
    scene = tmp_path / "meshless.toml"
    scene.write_text("width = 32\nheight = 24\nmode = \"none\"\n")
    cli("render", "--scene", scene, "-o", "meshless.png")
    assert colours(read(tmp_path / "meshless.png")) == {(0, 0, 0), tuple(DEFAULT_COLOR)}


def test_cli_matches_the_api(tmp_path):
    import polyshade

    image = render(tmp_path / "out.png", *SMALL, "--mode", "gouraud", "--light", "point:1,2,3")
    scene = polyshade.load_scene({"width": 64, "height": 48, "mode": "gouraud",
                                  "lights": [{"type": "point", "position": [1, 2, 3]}]})
    assert np.array_equal(polyshade.render(polyshade.load_mesh(SPHERE), scene), image)


# ---------------------------------------------------------------------------------------------
# Real processes: the installed console script and `python -m polyshade`


def _run(command, cwd):
    proc = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=120)
    return proc


def _check(proc, expect=0):
    assert proc.returncode == expect, (f"{proc.args}: exit {proc.returncode}\n--- stdout ---\n{proc.stdout}"
                                       f"\n--- stderr ---\n{proc.stderr}")


def test_console_script(tmp_path):
    script = shutil.which("polyshade")
    assert script, "the polyshade console script is not installed (pip install -e .)"
    proc = _run([script, "render", str(SPHERE), *SMALL, "--stats", "-o", "out.png"], tmp_path)
    _check(proc)
    assert proc.stdout == "" and "stats:" in proc.stderr
    in_process = render(tmp_path / "in.png", *SMALL)
    assert np.array_equal(read(tmp_path / "out.png"), in_process)
    proc = _run([script, "--version"], tmp_path)
    _check(proc)
    assert proc.stdout.strip() == f"polyshade, version {__version__}"


def test_python_dash_m(tmp_path):
    proc = _run([sys.executable, "-m", "polyshade", "render", str(CUBE), *SMALL, "--mode", "flat", "-o", "out.png"],
                tmp_path)
    _check(proc)
    assert proc.stdout == "" and proc.stderr == ""
    assert np.array_equal(read(tmp_path / "out.png"), render(tmp_path / "in.png", *SMALL, "--mode", "flat", mesh=CUBE))
    proc = _run([sys.executable, "-m", "polyshade", "--help"], tmp_path)
    _check(proc)
    assert "render" in proc.stdout


# ---------------------------------------------------------------------------------------------
# Bad inputs: one line on stderr naming the problem, the documented exit code, no traceback,
# no output file left behind.


def _bad_files(root):
    """The broken inputs the table refers to, under `root`."""
    (root / "folder.obj").mkdir()
    (root / "points.xyz").write_text("0 0 0\n1 0 0\n0 1 0\n")
    (root / "empty.obj").write_text("")
    (root / "garbage.obj").write_text("this is not\nan obj file at all\n")
    (root / "bad.json").write_text('{"mesh": "x.obj", "width": 64,\n')
    (root / "bad.toml").write_text('width = = 3\n')
    (root / "unknown.json").write_text(json.dumps({"width": 64, "colour": [1, 0, 0]}))
    (root / "nomesh.json").write_text(json.dumps({"mesh": "not_there.obj"}))
    (root / "out" / "existing.png").mkdir(parents=True)  # a directory as output


# (id, arguments with {d} = the inputs' folder and {o} = the output folder, exit code, words the line names)
BAD_INPUTS = [
    ("missing-model", ["{d}/missing.obj", "-o", "{o}/x.png"], 1, ["missing.obj"]),
    ("directory-model", ["{d}/folder.obj", "-o", "{o}/x.png"], 1, ["folder.obj", "directory"]),
    ("unsupported-extension", ["{d}/points.xyz", "-o", "{o}/x.png"], 1, ["points.xyz", ".xyz"]),
    ("empty-obj", ["{d}/empty.obj", "-o", "{o}/x.png"], 1, ["empty.obj", "empty"]),
    ("garbage-obj", ["{d}/garbage.obj", "-o", "{o}/x.png"], 1, ["garbage.obj"]),
    ("bad-json-scene", ["--scene", "{d}/bad.json", "-o", "{o}/x.png"], 1, ["bad.json", "JSON"]),
    ("bad-toml-scene", ["--scene", "{d}/bad.toml", "-o", "{o}/x.png"], 1, ["bad.toml", "TOML"]),
    ("missing-scene", ["--scene", "{d}/nowhere.json", "-o", "{o}/x.png"], 1, ["nowhere.json"]),
    ("scene-unknown-key", ["--scene", "{d}/unknown.json", "-o", "{o}/x.png"], 2, ["unknown.json", "colour"]),
    ("scene-missing-mesh", ["--scene", "{d}/nomesh.json", "-o", "{o}/x.png"], 1, ["not_there.obj"]),
    ("negative-shininess", [SPHERE, "--shininess", "-1", "-o", "{o}/x.png"], 2, ["shininess", "-1"]),
    ("size-0x10", [SPHERE, "--size", "0x10", "-o", "{o}/x.png"], 2, ["width", "0"]),
    ("size-abc", [SPHERE, "--size", "abc", "-o", "{o}/x.png"], 2, ["--size", "abc"]),
    ("eye-is-target", [SPHERE, "--eye", "1,2,3", "--target", "1,2,3", "-o", "{o}/x.png"], 2, ["eye", "target"]),
    ("up-parallel-to-view", [SPHERE, "--eye", "0,3,0", "--up", "0,1,0", "-o", "{o}/x.png"], 2, ["up", "parallel"]),
    ("unknown-mode", [SPHERE, "--mode", "toon", "-o", "{o}/x.png"], 2, ["--mode", "toon"]),
    ("bad-light", [SPHERE, "--light", "sun:1,2", "-o", "{o}/x.png"], 2, ["--light", "sun:1,2"]),
    ("bad-light-vector", [SPHERE, "--light", "directional:1,2", "-o", "{o}/x.png"], 2, ["--light"]),
    ("colour-out-of-range", [SPHERE, "--color", "2,0,0", "-o", "{o}/x.png"], 2, ["--color"]),
    ("zero-threads", [SPHERE, "--threads", "0", "-o", "{o}/x.png"], 2, ["--threads"]),
    ("far-before-near", [SPHERE, "--near", "5", "--far", "1", "-o", "{o}/x.png"], 2, ["far", "near"]),
    ("unknown-option", [SPHERE, "--colour", "1,0,0", "-o", "{o}/x.png"], 2, ["--colour"]),
    ("missing-output-folder", [SPHERE, "-o", "{o}/no/such/dir/x.png"], 1, ["x.png", "does not exist"]),
    ("unknown-output-extension", [SPHERE, "-o", "{o}/x.gif"], 1, ["x.gif", ".gif"]),
    ("no-output-extension", [SPHERE, "-o", "{o}/x"], 1, ["x", "no extension"]),
    ("directory-output", [SPHERE, "-o", "{o}/existing.png"], 1, ["existing.png", "directory"]),
    ("jpg-with-alpha", [SPHERE, "--alpha", "-o", "{o}/x.jpg"], 1, ["x.jpg", "alpha"]),
]


def _expand(args, inputs, outputs):
    return [str(a).replace("{d}", str(inputs)).replace("{o}", str(outputs)) for a in args]


def _check_bad_run(stdout, stderr, code, expect, words, outputs, before, args):
    context = f"polyshade {' '.join(args)}\n--- stdout ---\n{stdout}\n--- stderr ---\n{stderr}"
    assert code == expect, f"exit code {code}, expected {expect}\n{context}"
    assert "Traceback" not in stdout + stderr, context
    assert stdout == "", context
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr\n{context}"
    assert lines[0].startswith("polyshade: error: "), context
    for word in words:
        assert word in lines[0], f"{word!r} not named\n{context}"
    left = sorted(p.name for p in outputs.rglob("*"))
    assert left == before, f"files left behind: {sorted(set(left) - set(before))}\n{context}"


@pytest.fixture
def bad_dirs(tmp_path):
    _bad_files(tmp_path)
    outputs = tmp_path / "out"
    return tmp_path, outputs, sorted(p.name for p in outputs.rglob("*"))


@pytest.mark.parametrize("args, expect, words", [case[1:] for case in BAD_INPUTS], ids=[c[0] for c in BAD_INPUTS])
def test_bad_input(bad_dirs, args, expect, words):
    inputs, outputs, before = bad_dirs
    args = ["render", *_expand(args, inputs, outputs)]
    result = CliRunner().invoke(main, args)
    # Anything but a clean exit (an exception that escaped) would be a traceback outside the runner.
    assert result.exception is None or isinstance(result.exception, SystemExit), _describe(result, args)
    _check_bad_run(result.stdout, result.stderr, result.exit_code, expect, words, outputs, before, args)


@pytest.mark.parametrize("case", ["missing-model", "garbage-obj", "bad-json-scene", "negative-shininess",
                                  "unknown-mode", "directory-output", "jpg-with-alpha"])
def test_bad_input_in_a_real_process(bad_dirs, case):
    inputs, outputs, before = bad_dirs
    args, expect, words = next(c[1:] for c in BAD_INPUTS if c[0] == case)
    args = ["render", *_expand(args, inputs, outputs)]
    proc = _run([sys.executable, "-m", "polyshade", *args], inputs)
    _check_bad_run(proc.stdout, proc.stderr, proc.returncode, expect, words, outputs, before, args)


def test_a_failed_run_keeps_an_existing_output(tmp_path):
    out = tmp_path / "keep.png"
    out.write_bytes(b"old")
    cli("render", tmp_path / "missing.obj", "-o", out, expect=1)
    assert out.read_bytes() == b"old"
    assert sorted(os.listdir(tmp_path)) == ["keep.png"]


def test_first_compile_is_announced_once_on_a_terminal_only(monkeypatch, capsys):
    import sys

    import polyshade.kernels
    from polyshade.cli._common import note_first_compile

    monkeypatch.setattr(polyshade.kernels, "cache_is_warm", lambda: False)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    note_first_compile()
    assert "compiling the rendering kernels" in capsys.readouterr().err
    monkeypatch.setattr(polyshade.kernels, "cache_is_warm", lambda: True)
    note_first_compile()
    assert capsys.readouterr().err == ""                      # a warm cache: nothing to say
    monkeypatch.setattr(polyshade.kernels, "cache_is_warm", lambda: False)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    note_first_compile()
    assert capsys.readouterr().err == ""                      # not a terminal: quiet


def test_cache_is_warm_after_a_render():
    import polyshade.kernels
    from polyshade.mesh import Mesh
    from polyshade.pipeline import render_frame
    from polyshade.primitives import icosphere
    from polyshade.scene import load_scene

    render_frame(Mesh.from_arrays(*icosphere(0)), load_scene({"width": 8, "height": 8}))
    assert polyshade.kernels.cache_is_warm()


def test_the_console_script_runs_without_the_collector_and_freezes_it_after_the_command(monkeypatch):
    # run() is the installed entry point (pyproject's [project.scripts]); main() stays as it was.
    import gc
    import tomllib

    import polyshade.cli as cli

    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["polyshade"] == "polyshade.cli:run"
    collector_on = []

    def command():
        collector_on.append(gc.isenabled())
        sys.exit(3)

    monkeypatch.setattr(cli, "main", command)
    gc.collect()
    assert gc.get_freeze_count() == 0 and gc.isenabled()
    try:
        with pytest.raises(SystemExit) as exited:
            cli.run()
        assert exited.value.code == 3
        assert collector_on == [False]
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()
        gc.enable()


def test_resume_garbage_collection_turns_the_collector_back_on_only_after_run_turned_it_off():
    import gc

    from polyshade.cli._common import resume_garbage_collection

    assert gc.isenabled()
    frozen = gc.get_freeze_count()
    resume_garbage_collection()  # in-process callers keep their collector: nothing frozen
    assert gc.isenabled() and gc.get_freeze_count() == frozen
    gc.disable()  # as run() leaves it
    try:
        resume_garbage_collection()
        assert gc.isenabled()
        assert gc.get_freeze_count() > frozen  # the start-up objects are not walked again
    finally:
        gc.unfreeze()
        gc.enable()


@pytest.mark.parametrize("command", ["batch", "turntable"])
def test_commands_that_go_on_working_turn_the_collector_back_on(tmp_path, command):
    code = textwrap.dedent("""
        import gc, sys
        import polyshade.cli._common as common
        seen = []
        original = common.resume_garbage_collection
        def spy():
            seen.append(gc.isenabled())
            original()
            seen.append(gc.isenabled())
        import polyshade.cli  # its package binds the names batch and turntable to the commands
        for name in ("polyshade.cli.batch", "polyshade.cli.turntable"):
            sys.modules[name].resume_garbage_collection = spy
        from polyshade.cli import run
        sys.argv = ["polyshade"] + sys.argv[1:]
        try:
            run()
        finally:
            print(seen)
        """)
    meshes = tmp_path / "in"
    meshes.mkdir()
    (meshes / "t.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    args = {"batch": ["batch", str(meshes), "--out", str(tmp_path / "out"), "--size", "32x24", "--no-progress"],
            "turntable": ["turntable", str(meshes / "t.obj"), "--frames", "2", "--size", "32x24",
                          "-o", str(tmp_path / "t.gif")]}[command]
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[False, True]"
