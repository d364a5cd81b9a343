"""`polyshade compare`, `turntable`, `info` and `diff`: each option, a real process of the console
script per command, and a bad-input table per command (one line, documented exit code, no traceback,
no output file). Helpers come from tests/test_cli.py. Images are small so the file runs in seconds.
"""
import json
import shutil

import imageio.v3 as iio
import numpy as np
import pytest
from click.testing import CliRunner

from polyshade.cli import main
from test_cli import CUBE, SPHERE, _check, _check_bad_run, _describe, _run, cli, read

TILE = ["--size", "48x40"]


# ---------------------------------------------------------------------------------------------
# compare


def test_compare_grid_has_one_tile_per_mode(tmp_path):
    out = tmp_path / "grid.png"
    result = cli("compare", SPHERE, *TILE, "-o", out)
    assert result.stdout == "" and result.stderr == ""
    grid = read(out)
    two = read(tmp_path / "two.png") if cli("compare", SPHERE, *TILE, "--modes", "flat,phong",
                                              "-o", tmp_path / "two.png") else None
    assert grid.shape[1] > 1.8 * two.shape[1]  # four tiles against two
    # The tiles are the renders themselves: the phong tile appears in the grid pixel for pixel.
    phong = read(_render(tmp_path, "phong"))
    assert _contains(grid, phong) and _contains(two, phong)
    assert _contains(grid, read(_render(tmp_path, "none")))


def _render(tmp_path, mode):
    path = tmp_path / f"{mode}.png"
    cli("render", SPHERE, *TILE, "--mode", mode, "-o", path)
    return path


def _contains(big, small):
    h, w = small.shape[:2]
    for y in range(big.shape[0] - h + 1):
        row = big[y:y + h]
        for x in range(big.shape[1] - w + 1):
            if row[0, x, 0] == small[0, 0, 0] and np.array_equal(row[:, x:x + w], small):
                return True
    return False


def test_compare_diff_to_phong_adds_a_heat_row_and_prints_figures(tmp_path):
    plain = read(_grid(tmp_path, "plain.png"))
    result = cli("compare", SPHERE, *TILE, "--diff-to", "phong", "-o", tmp_path / "d.png")
    heat = read(tmp_path / "d.png")
    assert heat.shape[0] > 1.6 * plain.shape[0] and heat.shape[1] == plain.shape[1]
    lines = result.stdout.strip().splitlines()
    assert [line.split(":")[0] for line in lines] == ["none", "flat", "gouraud"]  # phong is the reference
    assert all("MAE" in line and "PSNR" in line for line in lines)


def _grid(tmp_path, name, *args):
    cli("compare", SPHERE, *TILE, *args, "-o", tmp_path / name)
    return tmp_path / name


def test_compare_diff_to_sphere_detects_a_unit_sphere(tmp_path):
    result = cli("compare", SPHERE, *TILE, "--diff-to", "sphere", "-o", tmp_path / "s.png")
    figures = {line.split(":")[0]: float(line.split("MAE ")[1].split()[0]) for line in result.stdout.splitlines()}
    assert set(figures) == {"none", "flat", "gouraud", "phong"}
    assert figures["phong"] < figures["gouraud"] < figures["none"]  # Phong is closest to the exact sphere
    # The cube is not a sphere: refused, with the reason, unless asserted.
    refused = cli("compare", CUBE, *TILE, "--diff-to", "sphere", "-o", tmp_path / "c.png", expect=2)
    assert "not a unit sphere" in refused.stderr and "--assume-sphere" in refused.stderr
    assert not (tmp_path / "c.png").exists()
    cli("compare", CUBE, *TILE, "--diff-to", "sphere", "--assume-sphere", "-o", tmp_path / "c.png")
    assert (tmp_path / "c.png").exists()


def test_compare_heat_scale_changes_the_maps(tmp_path):
    a = read(_grid(tmp_path, "a.png", "--diff-to", "phong", "--heat-scale", "4"))
    b = read(_grid(tmp_path, "b.png", "--diff-to", "phong", "--heat-scale", "200"))
    assert a.shape == b.shape and not np.array_equal(a, b)


# ---------------------------------------------------------------------------------------------
# turntable


def test_turntable_gif_frames_turn(tmp_path):
    out = tmp_path / "spin.gif"
    result = cli("turntable", CUBE, *TILE, "--frames", "4", "--eye", "0,1.5,5", "-o", out)
    assert result.stdout == "" and result.stderr == ""  # quiet by default (not a terminal)
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (4, 40, 48)
    # Frame 0 is the plain render with the same camera (up to GIF's palette) ...
    still = read(_still(tmp_path, "0,1.5,5"))
    assert np.abs(frames[0][..., :3].astype(int) - still).mean() < 2
    # ... and a quarter turn of a cube looks like frame 0 again, an eighth does not.
    eighth = cli("turntable", CUBE, *TILE, "--frames", "8", "--degrees", "90", "--eye", "0,1.5,5",
                 "-o", tmp_path / "e.gif")
    assert eighth.exit_code == 0
    e = iio.imread(tmp_path / "e.gif", index=None)[..., :3].astype(int)
    assert np.abs(e[4] - e[0]).mean() > 5


def _still(tmp_path, eye):
    cli("render", CUBE, *TILE, "--eye", eye, "-o", tmp_path / "still.png")
    return tmp_path / "still.png"


def test_turntable_lights_follow_by_default(tmp_path):
    args = [SPHERE, *TILE, "--frames", "4", "--eye", "0,0,3"]
    cli("turntable", *args, "-o", tmp_path / "follow.gif")
    cli("turntable", *args, "--world-lights", "-o", tmp_path / "world.gif")
    follow = iio.imread(tmp_path / "follow.gif", index=None)[..., :3].astype(int)
    world = iio.imread(tmp_path / "world.gif", index=None)[..., :3].astype(int)
    # A sphere with the lights turning along looks the same in every frame; with world lights it does not.
    assert np.abs(follow[2] - follow[0]).mean() < 1.5
    assert np.abs(world[2] - world[0]).mean() > 10


def test_turntable_progress_bar_goes_to_stderr(tmp_path):
    result = cli("turntable", SPHERE, *TILE, "--frames", "2", "--progress", "-o", tmp_path / "p.gif")
    assert "turntable" in result.stderr and result.stdout == ""


def test_turntable_mp4_needs_the_ffmpeg_extra(tmp_path):
    import importlib.util

    if importlib.util.find_spec("imageio_ffmpeg") is not None:
        cli("turntable", SPHERE, *TILE, "--frames", "2", "-o", tmp_path / "s.mp4")
        assert (tmp_path / "s.mp4").stat().st_size > 0
        return
    result = cli("turntable", SPHERE, *TILE, "--frames", "2", "-o", tmp_path / "s.mp4", expect=1)
    assert "polyshade[video]" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# info


def test_info_cube(tmp_path):
    text = cli("info", CUBE).stdout
    for words in ("vertices", "8", "watertight", "yes", "consistent", "outward", "camera (auto-framed)"):
        assert words in text
    data = json.loads(cli("info", CUBE, "--json").stdout)
    assert data["vertices"] == 8 and data["triangles"] == 12 and data["polygons_by_size"] == {"3": 12}
    assert data["watertight"] and data["winding_consistent"] and data["orientation"] == "outward"
    assert data["bounding_box"]["min"] == [-1, -1, -1] and data["bounding_box"]["max"] == [1, 1, 1]
    assert data["degenerate_triangles"] == 0 and data["duplicate_triangles"] == 0
    assert data["file_normals"] is None and data["vertex_colors"] is False
    # The camera is the one render auto-frames.
    dumped = json.loads(cli("render", CUBE, "--dump-scene").stdout)["camera"]
    assert data["camera"] == dumped


def test_info_finds_quads_open_edges_bad_winding_degenerate_and_duplicates(tmp_path):
    obj = tmp_path / "odd.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nvn 0 0 1\n"
                   "f 1//1 2//1 3//1 4//1\n"   # a quad
                   "f 2 5 3\n"                # a triangle
                   "f 3 5 2\n"                # the same triangle again, reversed
                   "f 1 2 2\n"                # degenerate
                   "f 3 2 5\n")               # winding disagrees with 'f 2 5 3'... a duplicate too
    data = json.loads(cli("info", obj, "--json").stdout)
    assert data["polygons_by_size"] == {"3": 4, "4": 1} and data["polygons"] == 5 and data["triangles"] == 6
    assert not data["watertight"] and data["boundary_edges"] > 0
    assert data["degenerate_triangles"] == 1 and data["duplicate_triangles"] == 2
    assert not data["winding_consistent"]
    assert data["file_normals"]["vertices_with_normal"] > 0
    text = cli("info", obj).stdout
    assert "quads" in text and "inconsistent" in text


def test_info_ply_and_scene_camera(tmp_path):
    ply = tmp_path / "q.ply"
    ply.write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                   "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                   "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                   "0 0 0 255 0 0\n1 0 0 0 255 0\n1 1 0 0 0 255\n0 1 0 255 255 255\n4 0 1 2 3\n")
    scene = tmp_path / "s.json"
    scene.write_text(json.dumps({"mesh": "q.ply", "camera": {"eye": [0, 0, 5]}}))
    data = json.loads(cli("info", "--scene", scene, "--json").stdout)
    assert data["polygons_by_size"] == {"4": 1} and data["vertex_colors"] is True
    assert data["camera_source"] == "scene" and data["camera"]["eye"] == [0, 0, 5]


# ---------------------------------------------------------------------------------------------
# diff


def _pair(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    cli("render", SPHERE, *TILE, "--alpha", "--mode", "phong", "-o", a)
    cli("render", SPHERE, *TILE, "--alpha", "--mode", "gouraud", "-o", b)
    return a, b


def test_diff_figures_match_the_metrics(tmp_path):
    from polyshade.metrics import image_error

    a, b = _pair(tmp_path)
    data = json.loads(cli("diff", a, b, "--json").stdout)
    ia, ib = read(a), read(b)
    expected = image_error(ib, ia)
    assert data["mae"] == pytest.approx(expected.mae) and data["max_abs"] == expected.max_abs
    assert data["covered_both"] == expected.covered_both and data["only_a"] == 0
    same = cli("diff", a, a).stdout
    assert "MAE 0.000" in same and "PSNR inf" in same


def test_diff_thresholds_gate_with_exit_1(tmp_path):
    a, b = _pair(tmp_path)
    cli("diff", a, b, "--max-error", "100")
    over = cli("diff", a, b, "--max-error", "0.01", expect=1)
    assert over.stderr.startswith("polyshade: over threshold: MAE") and len(over.stderr.splitlines()) == 1
    assert "MAE" in over.stdout  # the figures are still printed
    cli("diff", a, b, "--max-abs", "0", expect=1)
    cli("diff", a, b, "--min-psnr", "90", expect=1)
    cli("diff", a, a, "--max-abs", "0", "--min-psnr", "90", "--max-coverage-diff", "0")


def test_diff_coverage_from_alpha(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    cli("render", SPHERE, *TILE, "--alpha", "--background", "1,1,1", "-o", a)
    cli("render", CUBE, *TILE, "--alpha", "--eye", "0,0,9", "-o", b)
    data = json.loads(cli("diff", a, b, "--json").stdout)
    assert data["only_a"] > 0 and data["only_b"] == 0
    cli("diff", a, b, "--max-coverage-diff", "0", expect=1)
    # Without alpha every pixel is covered: the white background counts as an error.
    rgb = tmp_path / "rgb.png"
    cli("render", SPHERE, *TILE, "--background", "1,1,1", "-o", rgb)
    assert json.loads(cli("diff", rgb, rgb, "--json").stdout)["covered_both"] == 48 * 40


def test_diff_heat_map(tmp_path):
    a, b = _pair(tmp_path)
    cli("diff", a, b, "--heat", tmp_path / "h.png")
    heat = read(tmp_path / "h.png")
    assert heat.shape == (40, 48, 3)
    assert (heat[0, 0] == (40, 40, 40)).all()  # covered in neither: dark grey
    assert heat.max() > 100


# ---------------------------------------------------------------------------------------------
# Real processes of the installed console script, one per command


def test_console_script_every_command(tmp_path):
    script = shutil.which("polyshade")
    assert script
    _check(_run([script, "compare", str(SPHERE), *TILE, "--modes", "flat,phong", "-o", "g.png"], tmp_path))
    _check(_run([script, "turntable", str(SPHERE), *TILE, "--frames", "2", "-o", "t.gif"], tmp_path))
    info = _run([script, "info", str(CUBE), "--json"], tmp_path)
    _check(info)
    assert json.loads(info.stdout)["triangles"] == 12
    _check(_run([script, "diff", "g.png", "g.png", "--max-abs", "0"], tmp_path))
    over = _run([script, "diff", "g.png", "t.gif"], tmp_path)
    _check(over, expect=1)
    assert "Traceback" not in over.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.png", "t.gif"]


def test_help_teaches():
    for command in ("compare", "turntable", "info", "diff", "render"):
        text = cli(command, "--help").stdout
        assert "Examples:" in text, command
        assert ("--scene" in text) == (command != "diff"), command  # diff compares two images: no scene


# ---------------------------------------------------------------------------------------------
# Bad inputs, per command


def _bad_files(root):
    (root / "folder.obj").mkdir()
    (root / "points.xyz").write_text("0 0 0\n")
    (root / "garbage.obj").write_text("not an obj\n")
    (root / "bad.json").write_text('{"width": 64,\n')
    (root / "not.png").write_text("this is not a png")
    (root / "out" / "existing.png").mkdir(parents=True)
    (root / "out" / "existing.gif").mkdir(parents=True)


COMMON = [  # (id, args after the command with {d} inputs and {o} outputs, exit code, words)
    ("missing-model", ["{d}/missing.obj", "-o", "{o}/x.EXT"], 1, ["missing.obj"]),
    ("directory-model", ["{d}/folder.obj", "-o", "{o}/x.EXT"], 1, ["folder.obj", "directory"]),
    ("unsupported-extension", ["{d}/points.xyz", "-o", "{o}/x.EXT"], 1, [".xyz"]),
    ("garbage-obj", ["{d}/garbage.obj", "-o", "{o}/x.EXT"], 1, ["garbage.obj"]),
    ("malformed-scene", ["--scene", "{d}/bad.json", "-o", "{o}/x.EXT"], 1, ["bad.json", "JSON"]),
    ("missing-output-folder", [SPHERE, "-o", "{o}/no/dir/x.EXT"], 1, ["does not exist"]),
    ("directory-output", [SPHERE, "-o", "{o}/existing.EXT"], 1, ["existing", "directory"]),
    ("bad-size", [SPHERE, "--size", "0x3", "-o", "{o}/x.EXT"], 2, ["width"]),
]
COMPARE = COMMON + [
    ("unknown-mode", [SPHERE, "--modes", "flat,toon", "-o", "{o}/x.png"], 2, ["--modes", "toon"]),
    ("diff-to-missing-mode", [SPHERE, "--modes", "flat", "--diff-to", "phong", "-o", "{o}/x.png"], 2,
     ["--diff-to", "phong"]),
    ("diff-to-sphere-on-cube", [CUBE, "--diff-to", "sphere", "-o", "{o}/x.png"], 2, ["sphere", "--assume-sphere"]),
    ("assume-sphere-alone", [SPHERE, "--assume-sphere", "-o", "{o}/x.png"], 2, ["--assume-sphere"]),
    ("heat-scale-alone", [SPHERE, "--heat-scale", "3", "-o", "{o}/x.png"], 2, ["--heat-scale"]),
    ("gif-output", [SPHERE, "-o", "{o}/x.gif"], 1, [".gif"]),
]
TURNTABLE = COMMON + [
    ("png-output", [SPHERE, "-o", "{o}/x.png"], 1, [".png", ".gif"]),
    ("zero-frames", [SPHERE, "--frames", "0", "-o", "{o}/x.gif"], 2, ["--frames"]),
    ("zero-fps", [SPHERE, "--fps", "0", "-o", "{o}/x.gif"], 2, ["--fps"]),
    ("ssaa-too-big", [SPHERE, "--ssaa", "16", "--size", "4000x3000", "-o", "{o}/x.gif"], 2, ["--ssaa"]),
]
INFO = [c for c in COMMON if c[0] in ("missing-model", "directory-model", "unsupported-extension", "garbage-obj",
                                        "malformed-scene")]
INFO = [(i, [a for a in args if a not in ("-o", "{o}/x.EXT")], code, words) for i, args, code, words in INFO]
INFO += [("unknown-option", [CUBE, "--yaml"], 2, ["--yaml"])]
DIFF = [
    ("missing-a", ["{d}/missing.png", "{d}/not.png"], 1, ["missing.png"]),
    ("directory", ["{d}/folder.obj", "{d}/not.png"], 1, [".obj"]),
    ("not-an-image", ["{d}/a.png", "{d}/not.png"], 1, ["not.png", "cannot be read"]),
    ("unsupported-extension", ["{d}/a.png", "{d}/points.xyz"], 1, [".xyz"]),
    ("other-size", ["{d}/a.png", "{d}/b.png"], 1, ["b.png", "differs"]),
    ("heat-bad-extension", ["{d}/a.png", "{d}/a.png", "--heat", "{o}/h.gif"], 1, ["h.gif"]),
    ("heat-directory", ["{d}/a.png", "{d}/a.png", "--heat", "{o}/existing.png"], 1, ["directory"]),
    ("negative-threshold", ["{d}/a.png", "{d}/a.png", "--max-error", "-1"], 2, ["--max-error"]),
    ("one-argument", ["{d}/a.png"], 2, ["B"]),
]
TABLE = ([("compare", *c) for c in COMPARE] + [("turntable", *c) for c in TURNTABLE]
         + [("info", *c) for c in INFO] + [("diff", *c) for c in DIFF])
EXT = {"compare": "png", "turntable": "gif", "info": "png", "diff": "png"}


@pytest.fixture
def bad_dirs(tmp_path):
    _bad_files(tmp_path)
    iio.imwrite(tmp_path / "a.png", np.zeros((4, 5, 3), np.uint8))
    iio.imwrite(tmp_path / "b.png", np.zeros((5, 5, 3), np.uint8))
    outputs = tmp_path / "out"
    return tmp_path, outputs, sorted(p.name for p in outputs.rglob("*"))


@pytest.mark.parametrize("command, args, expect, words", [(c[0], *c[2:]) for c in TABLE],
                         ids=[f"{c[0]}-{c[1]}" for c in TABLE])
def test_bad_input(bad_dirs, command, args, expect, words):
    inputs, outputs, before = bad_dirs
    args = [command, *[str(a).replace("{d}", str(inputs)).replace("{o}", str(outputs)).replace("EXT", EXT[command])
                       for a in args]]
    result = CliRunner().invoke(main, args)
    assert result.exception is None or isinstance(result.exception, SystemExit), _describe(result, args)
    _check_bad_run(result.stdout, result.stderr, result.exit_code, expect, words, outputs, before, args)
