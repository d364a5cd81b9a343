"""`polyshade render`'s options from issue 5: --ssaa, --wireframe, --aov, --color vertex, -o -, --dump-scene.

Helpers come from tests/test_cli.py (CliRunner with stdout and stderr apart, the bad-input checks).
Images are small so that the file runs in seconds.
"""
import io
import json
import shutil
import subprocess

import imageio.v3 as iio
import numpy as np
import pytest
from click.testing import CliRunner

from polyshade.cli import main
from test_cli import SMALL, SPHERE, _check, _check_bad_run, _describe, _run, cli, colours, coverage, read



def render(out, *args, mesh=SPHERE):
    cli("render", *([] if mesh is None else [mesh]), *args, "-o", out)
    return read(out)


# ---------------------------------------------------------------------------------------------
# --ssaa


def test_ssaa_is_the_box_filter_of_the_big_render(tmp_path):
    aa = render(tmp_path / "aa.npy", *SMALL, "--ssaa", "3", "--alpha")
    big = render(tmp_path / "big.npy", "--size", "192x144", "--alpha")
    expected = big.reshape(48, 3, 64, 3, 4).mean(axis=(1, 3))
    alpha = expected[..., 3]
    assert np.allclose(aa[..., 3], alpha)
    covered = alpha > 0
    # RGB with alpha: the mean of the covered samples only (straight colour).
    straight = (big[..., :3] * big[..., 3:]).reshape(48, 3, 64, 3, 3).sum(axis=(1, 3)) / \
        big[..., 3].reshape(48, 3, 64, 3).sum(axis=(1, 3))[..., None].clip(1e-9)
    assert np.allclose(aa[covered][:, :3], straight[covered])
    # Without alpha: every sample averaged, the background included.
    flat = render(tmp_path / "flat.npy", *SMALL, "--ssaa", "3")
    assert np.allclose(flat, expected[..., :3])


def test_ssaa_softens_edges_and_1_changes_nothing(tmp_path):
    plain = render(tmp_path / "p.png", *SMALL, "--alpha")
    one = render(tmp_path / "one.png", *SMALL, "--alpha", "--ssaa", "1")
    assert np.array_equal(plain, one)
    aa = render(tmp_path / "aa.png", *SMALL, "--alpha", "--ssaa", "4")
    partial = (aa[..., 3] > 0) & (aa[..., 3] < 255)
    assert partial.sum() > 50  # an anti-aliased rim
    assert set(np.unique(plain[..., 3]).tolist()) == {0, 255}


# ---------------------------------------------------------------------------------------------
# --wireframe, --color vertex (the scene keys; the pipeline draws them)


def test_wireframe_options_reach_the_scene(tmp_path):
    result = cli("render", SPHERE, *SMALL, "--wireframe", "--wireframe-color", "1,0,0", "--wireframe-width", "2",
                 "--dump-scene")
    scene = json.loads(result.stdout)
    assert scene["wireframe"] is True and scene["wireframe_color"] == [1.0, 0.0, 0.0]
    assert scene["wireframe_width"] == 2.0


def test_wireframe_draws_edges_in_its_colour(tmp_path):
    args = ["--size", "160x120", "--mode", "none", "--color", "0,0,1"]
    plain = render(tmp_path / "p.png", *args)
    wire = render(tmp_path / "w.png", *args, "--wireframe", "--wireframe-color", "1,0,0")
    assert (255, 0, 0) not in colours(plain)
    red = (wire == (255, 0, 0)).all(axis=-1).sum()
    blue = (wire == (0, 0, 255)).all(axis=-1).sum()
    assert red > 300 and blue > 0.3 * (plain[..., 2] == 255).sum()
    wide = render(tmp_path / "wide.png", *args, "--wireframe", "--wireframe-color", "1,0,0", "--wireframe-width", "3")
    assert (wide == (255, 0, 0)).all(axis=-1).sum() > 1.5 * red


def _vertex_coloured_obj(path):
    """The icosahedron, each vertex coloured by its position: (x, y, z) * 0.5 + 0.5."""
    from polyshade.primitives import icosphere

    vertices, triangles = icosphere(1)
    lines = ["v {:.9g} {:.9g} {:.9g} {:.6f} {:.6f} {:.6f}".format(*v, *(np.asarray(v) * 0.5 + 0.5)) for v in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_color_vertex_sets_the_scene_key(tmp_path):
    mesh = _vertex_coloured_obj(tmp_path / "rgb.obj")
    scene = json.loads(cli("render", mesh, "--color", "vertex", "--dump-scene").stdout)
    assert scene["vertex_colors"] is True


def test_color_vertex_uses_the_mesh_colours(tmp_path):
    mesh = _vertex_coloured_obj(tmp_path / "rgb.obj")
    image = render(tmp_path / "v.png", *SMALL, "--mode", "none", "--color", "vertex", mesh=mesh)
    assert len(colours(image)) > 20  # interpolated vertex colours, not one material colour


# ---------------------------------------------------------------------------------------------
# --aov


def test_aov_depth_and_coverage_png(tmp_path):
    out = tmp_path / "out.png"
    cli("render", SPHERE, *SMALL, "--eye", "0,0,3", "--alpha", "--aov", "depth,coverage", "-o", out)
    rgba = read(out)
    depth = read(tmp_path / "out.depth.png")
    mask = read(tmp_path / "out.coverage.png")
    assert depth.dtype == np.uint16 and depth.shape == (48, 64)
    assert mask.dtype == np.uint8 and mask.shape == (48, 64)
    cover = coverage(rgba)
    assert np.array_equal(mask == 255, cover) and set(np.unique(mask).tolist()) == {0, 255}
    assert (depth[~cover] == 65535).all()
    # Documented mapping: (z_ndc + 1) / 2 * 65535; the nearest point (centre) is the smallest value.
    floats = tmp_path / "f.npy"
    cli("render", SPHERE, *SMALL, "--eye", "0,0,3", "--aov", "depth", "-o", floats)
    z = read(tmp_path / "f.depth.npy")
    assert np.isinf(z[~cover]).all() and (np.abs(z[cover]) <= 1).all()
    assert np.array_equal(depth[cover], np.floor((z[cover] + 1) / 2 * 65535 + 0.5).astype(np.uint16))
    assert depth[24, 32] == depth[cover].min() or abs(int(depth[24, 32]) - int(depth[cover].min())) < 200


def test_aov_beside_a_jpg_is_png(tmp_path):
    cli("render", SPHERE, *SMALL, "--aov", "coverage", "-o", tmp_path / "x.jpg")
    assert read(tmp_path / "x.coverage.png").shape == (48, 64)


def test_aov_normal(tmp_path):
    out = tmp_path / "n.png"
    cli("render", SPHERE, *SMALL, "--eye", "0,0,3", "--aov", "normal,coverage", "-o", out)
    rgb = read(tmp_path / "n.normal.png").astype(int)
    cover = read(tmp_path / "n.coverage.png") == 255
    assert (rgb[~cover] == 0).all()
    # The centre of a sphere seen from +z faces +z: (0, 0, 1) -> (128, 128, 255).
    assert np.abs(rgb[24, 32] - [128, 128, 255]).max() <= 12
    normals = np.load(_npy_normal(tmp_path))
    assert np.allclose(np.linalg.norm(normals[cover], axis=-1), 1, atol=1e-6)


@pytest.mark.parametrize("mode", ["flat", "gouraud", "phong"])
def test_aov_normal_alone_is_the_normal_beside_the_coverage(tmp_path, mode):
    # Without --alpha or a depth / coverage output the image path keeps no depth; the normal
    # output still zeroes its background from the coverage.
    cli("render", SPHERE, *SMALL, "--eye", "0,0,3", "--mode", mode, "--aov", "normal", "-o", tmp_path / "a.png")
    cli("render", SPHERE, *SMALL, "--eye", "0,0,3", "--mode", mode, "--aov", "normal,coverage",
        "-o", tmp_path / "b.png")
    assert np.array_equal(read(tmp_path / "a.normal.png"), read(tmp_path / "b.normal.png"))
    assert np.array_equal(read(tmp_path / "a.png"), read(tmp_path / "b.png"))


def _npy_normal(tmp_path):
    cli("render", SPHERE, *SMALL, "--eye", "0,0,3", "--aov", "normal", "-o", tmp_path / "n.npy")
    return tmp_path / "n.normal.npy"


# ---------------------------------------------------------------------------------------------
# -o - and --dump-scene


def test_output_to_stdout_is_png(tmp_path):
    result = cli("render", SPHERE, *SMALL, "-o", "-")
    assert result.stderr == ""
    image = iio.imread(io.BytesIO(result.stdout_bytes), extension=".png")
    assert np.array_equal(image, render(tmp_path / "f.png", *SMALL))


def test_dump_scene_reproduces_the_render(tmp_path):
    args = [SPHERE, *SMALL, "--mode", "gouraud", "--light", "point:1,2,3", "--ks", "0.8"]
    result = cli("render", *args, "--dump-scene", "-o", tmp_path / "ignored.png")
    assert not (tmp_path / "ignored.png").exists()  # nothing rendered
    scene = json.loads(result.stdout)
    assert set(scene["camera"]) == {"eye", "target", "up", "fov_y", "near", "far"}  # camera resolved
    (tmp_path / "s.json").write_text(result.stdout)
    again = render(tmp_path / "again.png", "--scene", tmp_path / "s.json", mesh=None)
    assert np.array_equal(again, render(tmp_path / "direct.png", *args[1:]))
    # A dumped scene dumps to itself.
    assert json.loads(cli("render", "--scene", tmp_path / "s.json", "--dump-scene").stdout) == scene


def test_dump_scene_notes_options_that_are_not_scene_keys():
    result = cli("render", SPHERE, "--ssaa", "2", "--dump-scene")
    assert "--ssaa" in result.stderr and json.loads(result.stdout)


def test_console_script_stdout_and_dump(tmp_path):
    script = shutil.which("polyshade")
    proc = subprocess.run([script, "render", str(SPHERE), *SMALL, "-o", "-"], cwd=tmp_path, capture_output=True,
                          timeout=120)
    assert proc.returncode == 0 and proc.stderr == b"", proc.stderr
    image = iio.imread(io.BytesIO(proc.stdout), extension=".png")
    assert np.array_equal(image, render(tmp_path / "f.png", *SMALL))
    assert list(p.name for p in tmp_path.iterdir()) == ["f.png"]  # nothing but the in-process render
    proc = _run([script, "render", str(SPHERE), "--dump-scene"], tmp_path)
    _check(proc)
    assert json.loads(proc.stdout)["mesh"] == str(SPHERE)


# ---------------------------------------------------------------------------------------------
# Bad inputs of the new options


BAD = [
    ("ssaa-zero", [SPHERE, "--ssaa", "0", "-o", "{o}/x.png"], 2, ["--ssaa"]),
    ("ssaa-too-big", [SPHERE, "--ssaa", "16", "--size", "4000x3000", "-o", "{o}/x.png"], 2, ["--ssaa", "64000"]),
    ("ssaa-not-int", [SPHERE, "--ssaa", "two", "-o", "{o}/x.png"], 2, ["--ssaa"]),
    ("aov-unknown", [SPHERE, "--aov", "depth,albedo", "-o", "{o}/x.png"], 2, ["--aov", "albedo"]),
    ("aov-empty", [SPHERE, "--aov", ",", "-o", "{o}/x.png"], 2, ["--aov"]),
    ("aov-with-stdout", [SPHERE, "--aov", "depth", "-o", "-"], 2, ["--aov", "stdout"]),
    ("aov-beside-directory", [SPHERE, "--aov", "depth", "-o", "{o}/d.png"], 1, ["d.depth.png", "directory"]),
    ("color-vertex-without-colours", [SPHERE, "--color", "vertex", "-o", "{o}/x.png"], 2, ["vertex", "icosphere2.obj"]),
    ("wireframe-width-zero", [SPHERE, "--wireframe", "--wireframe-width", "0", "-o", "{o}/x.png"], 2,
     ["wireframe_width"]),
    ("wireframe-bad-colour", [SPHERE, "--wireframe-color", "red", "-o", "{o}/x.png"], 2, ["--wireframe-color"]),
    ("dump-missing-model", ["{d}/missing.obj", "--dump-scene"], 1, ["missing.obj"]),
    ("dump-bad-scene", ["--scene", "{d}/bad.json", "--dump-scene"], 1, ["bad.json"]),
]


@pytest.fixture
def dirs(tmp_path):
    (tmp_path / "bad.json").write_text("{")
    out = tmp_path / "out"
    (out / "d.depth.png").mkdir(parents=True)
    return tmp_path, out, sorted(p.name for p in out.rglob("*"))


@pytest.mark.parametrize("args, expect, words", [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_bad_render_option(dirs, args, expect, words):
    inputs, outputs, before = dirs
    args = ["render", *[str(a).replace("{d}", str(inputs)).replace("{o}", str(outputs)) for a in args]]
    result = CliRunner().invoke(main, args)
    assert result.exception is None or isinstance(result.exception, SystemExit), _describe(result, args)
    _check_bad_run(result.stdout, result.stderr, result.exit_code, expect, words, outputs, before, args)
