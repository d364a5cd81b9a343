"""Tests of polyshade.scene: SPEC defaults, loading, validation, overrides, auto-framing, parsers."""

import copy
import dataclasses
import json
import math
import os
import re
from pathlib import Path

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from polyshade.errors import SceneError, SceneFileError
from polyshade.scene import (
    Camera,
    Light,
    Material,
    ResolvedCamera,
    Scene,
    load_scene,
    parse_color,
    parse_light,
    parse_size,
    parse_vector,
    resolve_camera,
)

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
REFERENCE_SCENES = SHARED / "reference" / "scenes"
INV_SQRT3 = 1 / math.sqrt(3)


def reference_scene_files():
    if not REFERENCE_SCENES.is_dir():
        return [pytest.param(None, marks=pytest.mark.skip(reason=f"no reference scenes at {REFERENCE_SCENES}"))]
    return sorted(REFERENCE_SCENES.glob("*.json"))


def close(a, b, tol=1e-12):
    return len(a) == len(b) and all(math.isclose(x, y, rel_tol=tol, abs_tol=tol) for x, y in zip(a, b))


# ------------------------------------------------------------------------------------------
# Defaults: SPEC.md's numbers, written out here so that a changed default fails.

def test_scene_defaults_are_spec_numbers():
    scene = Scene()
    assert scene.mesh is None
    assert (scene.width, scene.height) == (800, 600)
    assert scene.mode == "phong"
    assert scene.camera == Camera(None, None, None, None, None, None)
    assert scene.ambient == (1.0, 1.0, 1.0)
    assert scene.background == (0.0, 0.0, 0.0)
    assert scene.reflection == "phong"
    assert scene.normals == "mean"
    assert scene.crease_angle is None
    assert scene.cull == "auto"
    assert scene.perspective_correct is True
    assert scene.srgb is False
    assert scene.wireframe is False
    assert load_scene() == scene
    assert load_scene({}) == scene


def test_default_material_and_light_are_spec_numbers():
    material = Scene().material
    assert (material.color, material.ka, material.kd, material.ks, material.shininess) == ((0.9, 0.5, 0.2), 0.2, 0.7, 0.5, 32.0)
    (light,) = Scene().lights
    assert light.type == "directional"
    assert close(light.direction, (-INV_SQRT3, INV_SQRT3, INV_SQRT3))
    assert light.color == (1.0, 1.0, 1.0)
    assert light.position is None and light.attenuation is None


def test_camera_with_eye_takes_spec_example_values():
    resolved = resolve_camera(Camera(eye=(0, 0, 3)), (-1, -1, -1), (1, 1, 1))
    assert resolved == ResolvedCamera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0),
                                      fov_y=45.0, near=0.1, far=100.0)
    # The mesh bounds play no part once the eye is given.
    assert resolve_camera(Camera(eye=(0, 0, 3), fov_y=30), (5, 5, 5), (9, 9, 9)).fov_y == 30.0


def test_spec_example_scene_equals_defaults():
    spec = SHARED / "SPEC.md"
    if not spec.is_file():
        pytest.skip(f"no SPEC.md at {spec}")
    example = re.search(r"```json\n(.*?)```", spec.read_text(), re.S)
    assert example, "SPEC.md has no ```json scene example"
    data = json.loads(example[1])
    scene = load_scene(data)
    camera = data.pop("camera")
    assert dataclasses.replace(scene, mesh=None, camera=Camera()) == Scene()
    # The example's camera is what a camera with only `eye` is completed with.
    assert resolve_camera(scene.camera, (0, 0, 0), (1, 1, 1)) == resolve_camera(Camera(eye=camera["eye"]), (0, 0, 0), (1, 1, 1))


# ------------------------------------------------------------------------------------------
# Loading.

@pytest.mark.parametrize("path", reference_scene_files(), ids=lambda p: p.stem if p else "absent")
def test_reference_scenes_load(path):
    scene = load_scene(path)
    raw = json.loads(path.read_text())
    assert os.path.isabs(scene.mesh)
    assert scene.mesh == os.path.normpath(os.path.join(path.parent, raw["mesh"]))
    assert (scene.width, scene.height, scene.mode) == (raw["width"], raw["height"], raw["mode"])
    assert scene.camera.eye == tuple(float(x) for x in raw["camera"]["eye"])
    assert load_scene(json.loads(json.dumps(scene.to_dict()))) == scene


SCENE_JSON = """{
  "mesh": "meshes/thing.obj", "width": 320, "height": 200, "mode": "gouraud",
  "camera": {"eye": [1, 2, 3], "fov_y": 30},
  "lights": [{"type": "point", "position": [0, 2, 2], "color": [1, 0.5, 0], "attenuation": [1, 0, 0.25]},
             {"type": "directional", "direction": [0, 0, 2]}],
  "ambient": [0.1, 0.1, 0.1], "material": {"ks": 0.8, "shininess": 8},
  "reflection": "blinn", "background": [0, 0, 0.5], "normals": "angle", "crease_angle": 30,
  "cull": "none", "perspective_correct": false, "srgb": true, "wireframe": true
}"""

SCENE_TOML = """
mesh = "meshes/thing.obj"
width = 320
height = 200
mode = "gouraud"
ambient = [0.1, 0.1, 0.1]
reflection = "blinn"
background = [0, 0, 0.5]
normals = "angle"
crease_angle = 30
cull = "none"
perspective_correct = false
srgb = true
wireframe = true

[camera]
eye = [1, 2, 3]
fov_y = 30

[material]
ks = 0.8
shininess = 8

[[lights]]
type = "point"
position = [0, 2, 2]
color = [1, 0.5, 0]
attenuation = [1, 0, 0.25]

[[lights]]
type = "directional"
direction = [0, 0, 2]
"""


def test_json_and_toml_give_the_same_scene(tmp_path):
    (tmp_path / "a.json").write_text(SCENE_JSON)
    (tmp_path / "a.toml").write_text(SCENE_TOML)
    from_json = load_scene(tmp_path / "a.json")
    assert load_scene(str(tmp_path / "a.toml")) == from_json
    assert from_json.mesh == str(tmp_path / "meshes" / "thing.obj")
    assert from_json.camera == Camera(eye=(1.0, 2.0, 3.0), fov_y=30.0)
    assert from_json.lights[0] == Light("point", position=(0, 2, 2), color=(1, 0.5, 0), attenuation=(1, 0, 0.25))
    assert from_json.lights[1].direction == (0.0, 0.0, 1.0)
    assert from_json.material == Material(ks=0.8, shininess=8.0)
    assert (from_json.crease_angle, from_json.srgb, from_json.perspective_correct) == (30.0, True, False)


def test_extension_is_case_insensitive(tmp_path):
    (tmp_path / "A.JSON").write_text('{"width": 10}')
    assert load_scene(tmp_path / "A.JSON").width == 10


def test_mesh_is_relative_to_the_scene_files_folder(tmp_path, monkeypatch):
    folder = tmp_path / "scenes" / "sub"
    folder.mkdir(parents=True)
    (folder / "s.json").write_text('{"mesh": "../meshes/m.obj"}')
    monkeypatch.chdir(tmp_path)  # a relative scene path must still resolve against the file's folder
    assert load_scene(Path("scenes/sub/s.json")).mesh == str(tmp_path / "scenes" / "meshes" / "m.obj")
    absolute = str(tmp_path / "elsewhere" / "m.obj")
    (folder / "abs.json").write_text(json.dumps({"mesh": absolute}))
    assert load_scene(folder / "abs.json").mesh == absolute


def test_dict_mesh_is_relative_to_the_current_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_scene({"mesh": "m.obj"}).mesh == str(tmp_path / "m.obj")
    assert Scene(mesh="x/../m.obj").mesh == str(tmp_path / "m.obj")
    assert load_scene({}).mesh is None


def test_json_null_means_not_given():
    scene = load_scene({"crease_angle": None, "mesh": None, "camera": {"eye": [0, 0, 3], "near": None}})
    assert scene.crease_angle is None and scene.mesh is None and scene.camera == Camera(eye=(0, 0, 3))


def test_light_direction_is_normalised_and_idempotent():
    light = Light("directional", direction=(-1, 1, 1))
    assert close(light.direction, (-INV_SQRT3, INV_SQRT3, INV_SQRT3), 1e-15)
    assert Light("directional", direction=light.direction).direction == light.direction
    assert Light("directional", direction=(0, 0, 1e-300)).direction == (0.0, 0.0, 1.0)
    assert Light("directional", direction=(3e300, 4e300, 0)).direction == (0.6, 0.8, 0.0)


def test_values_are_stored_as_tuples_of_floats():
    scene = Scene(camera=Camera(eye=[0, 0, 3]), ambient=[1, 1, 1], lights=[Light("point", position=[1, 2, 3])])
    assert scene.camera.eye == (0.0, 0.0, 3.0) and all(type(x) is float for x in scene.camera.eye)
    assert isinstance(scene.lights, tuple) and isinstance(scene.ambient, tuple)
    hash(scene)  # frozen and hashable, usable as a cache key


# ------------------------------------------------------------------------------------------
# Overrides.

def test_overrides_flat_and_nested_keys(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    base = load_scene({"camera": {"eye": [0, 0, 3], "fov_y": 30}, "material": {"ks": 0.8}})
    scene = base.with_overrides(width=64, height=None, eye=(1, 2, 3), near=0.5, ka=0.1, color=(1, 0, 0),
                                mode="flat", mesh="m.obj", srgb=True, crease_angle=None)
    assert (scene.width, scene.height, scene.mode, scene.srgb) == (64, 600, "flat", True)
    assert scene.camera == Camera(eye=(1, 2, 3), fov_y=30, near=0.5)  # the other camera keys are kept
    assert scene.material == Material(color=(1, 0, 0), ka=0.1, ks=0.8)
    assert scene.mesh == str(tmp_path / "m.obj")
    assert base.with_overrides() == base
    assert base.with_overrides(width=None, eye=None) == base


def test_overrides_of_whole_objects():
    base = Scene(camera=Camera(eye=(0, 0, 3), fov_y=30))
    assert base.with_overrides(camera={"fov_y": 60}).camera == Camera(fov_y=60)
    assert base.with_overrides(camera=Camera(), fov_y=20).camera == Camera(fov_y=20)
    assert base.with_overrides(material={"kd": 1}).material == Material(kd=1.0)
    light = parse_light("point:0,1,0")
    assert base.with_overrides(lights=[light, {"type": "directional", "direction": [0, 1, 0]}]).lights == (
        light, Light("directional", direction=(0, 1, 0)))
    assert base.with_overrides(lights=light).lights == (light,)
    assert base.with_overrides(lights=()).lights == ()


@pytest.mark.parametrize("overrides, key", [
    ({"ks": -1}, "material.ks"),
    ({"width": 0}, "width"),
    ({"fov_y": 180}, "camera.fov_y"),
    ({"eye": (0, 0, 0)}, "camera.eye"),  # now equal to the default target
    ({"mode": "toon"}, "mode"),
    ({"widht": 5}, "widht"),
    ({"camera": {"fovy": 5}}, "camera.fovy"),
    ({"lights": [{"type": "point"}]}, "lights[0].position"),
])
def test_overrides_are_validated(overrides, key):
    with pytest.raises(SceneError, match=re.escape(key)):
        Scene().with_overrides(**overrides)


# ------------------------------------------------------------------------------------------
# to_dict round trip.

unit = st.floats(0, 1)
color = st.tuples(unit, unit, unit)
coordinate = st.floats(-1e6, 1e6)
vector = st.tuples(coordinate, coordinate, coordinate)
nonzero_vector = vector.filter(lambda v: math.hypot(*v) > 1e-6)
positive = st.floats(0, 1e3)

lights = st.one_of(
    st.builds(Light, st.just("directional"), direction=nonzero_vector, color=color),
    st.builds(Light, st.just("point"), position=vector, color=color,
              attenuation=st.none() | st.tuples(positive, positive, positive).filter(lambda a: max(a) > 0)),
)


@st.composite
def cameras(draw):
    near = draw(st.none() | st.floats(1e-3, 10))
    far = draw(st.none() | st.floats(10.5, 1e4))
    fields = dict(target=draw(st.none() | vector), up=draw(st.none() | nonzero_vector),
                  fov_y=draw(st.none() | st.floats(1, 179)), near=near, far=far)
    if draw(st.booleans()):
        fields["eye"] = draw(vector)
    try:
        return Camera(**fields)
    except SceneError:  # eye == target, or up parallel to the view: rare, not what this tests
        assume(False)


scenes = st.builds(
    Scene,
    mesh=st.none() | st.just("/meshes/a b.obj"),
    width=st.integers(1, 32768), height=st.integers(1, 32768),
    mode=st.sampled_from(["none", "flat", "gouraud", "phong"]),
    camera=cameras(),
    lights=st.lists(lights, max_size=3).map(tuple),
    ambient=color,
    material=st.builds(Material, color=color, ka=positive, kd=positive, ks=positive, shininess=positive),
    reflection=st.sampled_from(["phong", "blinn"]), background=color,
    normals=st.sampled_from(["mean", "area", "angle", "file"]),
    crease_angle=st.none() | st.floats(0, 180),
    cull=st.sampled_from(["auto", "back", "none"]),
    perspective_correct=st.booleans(), srgb=st.booleans(), wireframe=st.booleans(),
)


@settings(max_examples=200, deadline=None)
@given(scenes)
def test_to_dict_round_trips_through_json(scene):
    text = json.dumps(scene.to_dict(), allow_nan=False)  # strict JSON: no NaN sneaks in
    assert load_scene(json.loads(text)) == scene


def test_to_dict_round_trips_through_a_file(tmp_path):
    scene = load_scene(json.loads(SCENE_JSON)).with_overrides(mesh="/abs/m.obj")
    (tmp_path / "dump.json").write_text(json.dumps(scene.to_dict()))
    assert load_scene(tmp_path / "dump.json") == scene


def test_resolved_camera_to_dict_repeats_the_run():
    resolved = resolve_camera(Camera(), (0, 0, 0), (1, 2, 3))
    scene = load_scene({"camera": resolved.to_dict()})
    assert resolve_camera(scene.camera, (5, 5, 5), (6, 6, 6)) == resolved


# ------------------------------------------------------------------------------------------
# Validation: every bad value raises SceneError with a one-line message naming the key.

VALID = {
    "mesh": "/m.obj", "camera": {"eye": [0, 0, 3]},
    "lights": [{"type": "directional", "direction": [-1, 1, 1]}, {"type": "point", "position": [0, 1, 0]}],
    "material": {},
}


def with_value(path, value):
    """VALID with the key at ``path`` (e.g. "lights[1].position" or "material.ks") set to value."""
    data = copy.deepcopy(VALID)
    *parents, last = re.findall(r"[a-z_]+|\[\d+\]", path)
    node = data
    for part in parents:
        node = node[int(part[1:-1])] if part.startswith("[") else node.setdefault(part, {})
    node[int(last[1:-1]) if last.startswith("[") else last] = value
    return data


NAN = float("nan")
BAD_VALUES = [
    ("width", 0, "width must be between 1 and 32768"),
    ("width", -5, "width"),
    ("height", 40000, "height must be between 1 and 32768"),
    ("width", 800.5, "width must be an integer"),
    ("width", "800", "width must be an integer"),
    ("height", True, "height must be an integer"),
    ("mode", "phongg", "mode must be one of none, flat, gouraud, phong"),
    ("reflection", "blin", "reflection"),
    ("normals", "smooth", "normals"),
    ("cull", "front", "cull"),
    ("mode", 3, "mode"),
    ("material.color", [1.2, 0, 0], "material.color must be 3 numbers in [0, 1]"),
    ("material.color", [0, 0], "material.color must be a list of 3 numbers"),
    ("material.color", "red", "material.color"),
    ("material.color", [NAN, 0, 0], "material.color"),
    ("ambient", [-0.1, 0, 0], "ambient"),
    ("background", [0, 0, 2], "background"),
    ("lights[0].color", [2, 2, 2], "lights[0].color"),
    ("lights[1].color", [0, "1", 0], "lights[1].color"),
    ("material.ka", -0.1, "material.ka must be >= 0, got -0.1"),
    ("material.kd", math.inf, "material.kd must be a finite number"),
    ("material.ks", "0.5", "material.ks must be a number"),
    ("material.shininess", -1, "material.shininess must be >= 0, got -1"),
    ("material.shininess", True, "material.shininess must be a number, got true"),
    ("material.shininess", NAN, "material.shininess must be a finite number"),
    ("camera.fov_y", 0, "camera.fov_y must be > 0"),
    ("camera.fov_y", 180, "camera.fov_y must be < 180"),
    ("camera.near", 0, "camera.near must be > 0"),
    ("camera.near", -1, "camera.near"),
    ("camera.far", 0.05, "camera.far must be greater than camera.near"),
    ("camera.far", -1, "camera.far"),
    ("camera.eye", [0, 0, 0], "camera.eye must differ from camera.target"),
    ("camera.eye", [0, 3, 0], "camera.up [0, 1, 0] must not be parallel"),
    ("camera.up", [0, 0, 0], "camera.up must not be zero"),
    ("camera.eye", [0, NAN, 3], "camera.eye[1] must be a finite number"),
    ("camera.target", [0, 0, math.inf], "camera.target[2]"),
    ("camera", [0, 0, 3], "camera must be an object"),
    ("lights[0].direction", [0, 0, 0], "lights[0].direction must not be zero"),
    ("lights[0].type", "spot", "lights[0].type must be one of directional, point"),
    ("lights[0].direction", None, "lights[0].direction is required"),
    ("lights[1].position", "here", "lights[1].position"),
    ("lights[1].attenuation", [-1, 0, 0], "lights[1].attenuation"),
    ("lights[1].attenuation", [0, 0, 0], "lights[1].attenuation [kc, kl, kq] must be >= 0 and not all zero"),
    ("lights[0].attenuation", [1, 0, 0], "unknown key 'lights[0].attenuation' for a directional light"),
    ("lights[1].direction", [1, 0, 0], "unknown key 'lights[1].direction' for a point light"),
    ("lights", {"type": "point"}, "lights must be a list"),
    ("lights", "point", "lights must be a list"),
    ("lights[1]", "sun", "lights[1] must be an object"),
    ("crease_angle", -1, "crease_angle must be >= 0"),
    ("crease_angle", 181, "crease_angle must be <= 180"),
    ("crease_angle", "30", "crease_angle must be a number"),
    ("perspective_correct", "yes", "perspective_correct must be true or false"),
    ("srgb", 1, "srgb must be true or false"),
    ("wireframe", 0, "wireframe"),
    ("mesh", 5, "mesh must be a non-empty path"),
    ("mesh", "", "mesh"),
    ("materail", {}, "unknown key 'materail' (did you mean 'material'?); allowed: mesh, width"),
    ("camera.fovy", 30, "unknown key 'camera.fovy' (did you mean 'camera.fov_y'?)"),
    ("material.shine", 3, "unknown key 'material.shine'"),
    ("lights[1].positon", [0, 0, 0], "unknown key 'lights[1].positon'"),
]


@pytest.mark.parametrize("path, value, message", BAD_VALUES, ids=[f"{p}={v!r}" for p, v, _ in BAD_VALUES])
def test_invalid_values_name_their_key(path, value, message):
    with pytest.raises(SceneError) as caught:
        load_scene(with_value(path, value))
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)
    assert caught.value.exit_code == 2


def test_the_valid_base_of_the_validation_cases_is_valid():
    load_scene(VALID)


def test_light_type_is_required():
    with pytest.raises(SceneError, match=re.escape("lights[0].type is required")):
        load_scene({"lights": [{"direction": [0, 1, 0]}]})


def test_point_light_without_position():
    with pytest.raises(SceneError, match=re.escape("lights[0].position is required for a point light")):
        load_scene({"lights": [{"type": "point"}]})
    with pytest.raises(SceneError, match=re.escape("light.position is required")):
        Light("point")


def test_direct_construction_is_validated():
    with pytest.raises(SceneError, match="material.shininess must be >= 0, got -1"):
        Material(shininess=-1)
    with pytest.raises(SceneError, match="width"):
        Scene(width=0)
    with pytest.raises(SceneError, match="lights must be a sequence of Light"):
        Scene(lights=({"type": "point"},))
    with pytest.raises(SceneError, match="camera.far must be greater than camera.near"):
        Camera(near=2, far=1)  # checked even without an eye when both are given
    with pytest.raises(SceneError, match="light.direction does not apply to a point light"):
        Light("point", position=(0, 0, 0), direction=(0, 0, 1))


def test_validation_error_in_a_file_names_file_and_key(tmp_path):
    path = tmp_path / "s.json"
    path.write_text('{"material": {"shininess": -1}}')
    with pytest.raises(SceneError) as caught:
        load_scene(path)
    assert str(path) in str(caught.value) and "material.shininess must be >= 0, got -1" in str(caught.value)


def test_nan_literal_in_a_json_file_is_rejected(tmp_path):
    path = tmp_path / "s.json"
    path.write_text('{"ambient": [NaN, 0, 0]}')
    with pytest.raises(SceneError, match="ambient"):
        load_scene(path)


@pytest.mark.parametrize("name, text, message", [
    ("missing.json", None, "not found"),
    ("bad.json", '{\n  "width": 10,\n  "height": \n}', "invalid JSON at line 4"),
    ("bad.toml", 'width = 10\nheight = = 3\n', "line 2"),
    ("list.json", "[1, 2]", "top level must be an object, got list"),
    ("scalar.json", "3", "top level must be an object"),
    ("scene.yaml", "width: 10", "unknown extension '.yaml'"),
    ("noext", "{}", "unknown extension"),
    ("dup.json", '{"width": 10, "width": 20}', "duplicate key 'width'"),
    ("binary.json", b"\xff\xfe{", "not UTF-8"),
])
def test_unreadable_scene_files(tmp_path, name, text, message):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    elif text is not None:
        path.write_text(text)
    with pytest.raises(SceneFileError) as caught:
        load_scene(path)
    assert message in str(caught.value) and str(path) in str(caught.value)
    assert "\n" not in str(caught.value)
    assert caught.value.exit_code == 1


def test_a_directory_is_not_a_scene_file(tmp_path):
    (tmp_path / "d.json").mkdir()
    with pytest.raises(SceneFileError, match="is a directory"):
        load_scene(tmp_path / "d.json")


def test_source_of_wrong_type():
    with pytest.raises(SceneError):
        load_scene(42)


# ------------------------------------------------------------------------------------------
# Auto-framing, against numbers worked out by hand.
# Box [0, 0, 0]-[2, 4, 4]: centre (1, 2, 2), diagonal sqrt(4 + 16 + 16) = 6, so r = 3.

BOX = ((0, 0, 0), (2, 4, 4))


def test_auto_framing_with_given_fov():
    # fov_y 60: sin(30 deg) = 0.5, d = 3 / 0.5 * 1.1 = 6.6; near = 6.6 - 6 = 0.6; far = 6.6 + 6 = 12.6.
    resolved = resolve_camera(Camera(fov_y=60), *BOX)
    assert resolved.target == (1.0, 2.0, 2.0)
    assert close(resolved.eye, (1.0, 2.0, 8.6))
    assert resolved.up == (0.0, 1.0, 0.0) and resolved.fov_y == 60.0
    assert math.isclose(resolved.near, 0.6) and math.isclose(resolved.far, 12.6)


def test_auto_framing_with_default_fov():
    # sin(22.5 deg) = 0.3826834323650898: d = 3 / 0.38268... = 7.839378, * 1.1 = 8.623316
    resolved = resolve_camera(Camera(), *BOX)
    assert close(resolved.eye, (1.0, 2.0, 2.0 + 8.623315568184085))
    assert math.isclose(resolved.near, 2.623315568184085) and math.isclose(resolved.far, 14.623315568184085)
    assert resolved.fov_y == 45.0
    assert resolve_camera(None or Camera(), *BOX) == resolve_camera(Scene().camera, *BOX)


def test_auto_framing_clamps_near():
    # fov_y 120: d = 3 / sin(60 deg) * 1.1 = 3.8105; d - 2r < 0, so near = d * 1e-3.
    resolved = resolve_camera(Camera(fov_y=120), *BOX)
    d = 3 / (math.sqrt(3) / 2) * 1.1
    assert math.isclose(resolved.near, d * 1e-3) and math.isclose(resolved.far, d + 6)


def test_auto_framing_keeps_given_near_far():
    resolved = resolve_camera(Camera(fov_y=60, near=0.01, far=1000), *BOX)
    assert (resolved.near, resolved.far) == (0.01, 1000.0)
    assert math.isclose(resolve_camera(Camera(fov_y=60, far=50), *BOX).near, 0.6)
    with pytest.raises(SceneError, match="auto-framed far"):
        resolve_camera(Camera(near=50), *BOX)


def test_auto_framing_keeps_given_target():
    # Target (1, 2, 0) is 2 from the centre: the sphere about it holding the box has r = 3 + 2 = 5.
    resolved = resolve_camera(Camera(target=(1, 2, 0), fov_y=60), *BOX)
    assert resolved.target == (1.0, 2.0, 0.0)
    assert close(resolved.eye, (1.0, 2.0, 11.0))  # d = 5 / 0.5 * 1.1 = 11
    assert math.isclose(resolved.near, 1.0) and math.isclose(resolved.far, 21.0)


@pytest.mark.parametrize("up, backwards", [
    ((1, 0, 0), (0, 0, 1)),                        # +z is already orthogonal to up
    ((0, 2, 0), (0, 0, 1)),
    ((0, 1, 1), (0, -INV_SQRT3 * math.sqrt(1.5), INV_SQRT3 * math.sqrt(1.5))),  # (0, -1, 1) / sqrt 2
    ((0, 0, 1), (0, -1, 0)),                       # up parallel to z: the -y fallback
    ((0, 0, -3), (0, -1, 0)),
])
def test_auto_framing_with_given_up(up, backwards):
    resolved = resolve_camera(Camera(up=up, fov_y=60), *BOX)
    assert resolved.up == tuple(float(x) for x in up)
    offset = tuple(e - t for e, t in zip(resolved.eye, resolved.target))
    assert close(offset, tuple(6.6 * b for b in backwards))
    assert abs(sum(o * u for o, u in zip(offset, up))) < 1e-9  # eye direction orthogonal to up


@pytest.mark.parametrize("point", [(1, 2, 3), (0, 0, 0), (1e20, -1e20, 1e20)])
def test_auto_framing_degenerate_box(point):
    resolved = resolve_camera(Camera(), point, point)
    values = (*resolved.eye, resolved.near, resolved.far)
    assert all(math.isfinite(x) for x in values)
    assert resolved.eye != resolved.target and 0 < resolved.near < resolved.far
    if max(abs(c) for c in point) < 1e6:  # r = 1 for a point not far from the origin
        assert math.isclose(resolved.eye[2] - resolved.target[2], 1 / math.sin(math.radians(22.5)) * 1.1)


def test_auto_framing_flat_box_is_not_degenerate():
    resolved = resolve_camera(Camera(fov_y=60), (-1, 0, 0), (1, 0, 0))  # r = 1
    assert close(resolved.eye, (0.0, 0.0, 2.2))


def test_auto_framing_accepts_numpy_bounds():
    np = pytest.importorskip("numpy")
    assert resolve_camera(Camera(fov_y=60), np.array(BOX[0], float), np.array(BOX[1])) == resolve_camera(Camera(fov_y=60), *BOX)


def test_auto_framing_rejects_inverted_bounds():
    with pytest.raises(ValueError):
        resolve_camera(Camera(), (1, 0, 0), (0, 0, 0))


# ------------------------------------------------------------------------------------------
# Command-line parsers.

def test_parse_size():
    assert parse_size("800x600") == (800, 600)
    assert parse_size(" 64X32 ") == (64, 32)


@pytest.mark.parametrize("text", ["800", "800x", "x600", "0x600", "800x600x3", "-800x600", "8.5x6", "40000x10",
                                  "²x2", "", None])
def test_parse_size_rejects(text):
    with pytest.raises(SceneError):
        parse_size(text)


def test_parse_color():
    assert parse_color("0.9,0.5,0.2") == (0.9, 0.5, 0.2)
    assert parse_color(" 1, 0 ,0 ") == (1.0, 0.0, 0.0)
    assert close(parse_color("#e6801a"), (230 / 255, 128 / 255, 26 / 255))
    assert parse_color("#FFFFFF") == (1.0, 1.0, 1.0)


@pytest.mark.parametrize("text", ["1,0", "1,0,0,0", "red", "1.5,0,0", "-0.1,0,0", "nan,0,0", "#fff", "#gggggg", "", "#"])
def test_parse_color_rejects(text):
    with pytest.raises(SceneError, match="background"):
        parse_color(text, key="background")


def test_parse_vector():
    assert parse_vector("0,0,3") == (0.0, 0.0, 3.0)
    assert parse_vector("-1e3, 2.5, -0") == (-1000.0, 2.5, 0.0)


@pytest.mark.parametrize("text", ["0,0", "0,0,3,4", "a,b,c", "inf,0,0", "nan,0,0", "", "0;0;3"])
def test_parse_vector_rejects(text):
    with pytest.raises(SceneError, match="eye"):
        parse_vector(text, key="eye")


def test_parse_light():
    assert parse_light("directional:-1,1,1") == Light("directional", direction=(-1, 1, 1))
    assert parse_light("directional:0,1,0:1,0,0") == Light("directional", direction=(0, 1, 0), color=(1, 0, 0))
    assert parse_light("point:0.5,-0.5,-0.5") == Light("point", position=(0.5, -0.5, -0.5))
    assert parse_light("Point:0,2,2:#ff0000:1,0,0.25") == Light("point", position=(0, 2, 2), color=(1, 0, 0),
                                                                attenuation=(1, 0, 0.25))
    assert parse_light("point:0,2,2::1,0,0.25").color == (1.0, 1.0, 1.0)


@pytest.mark.parametrize("text, message", [
    ("spot:0,1,0", "must look like"),
    ("directional", "must look like"),
    ("directional:0,0,0", "direction must not be zero"),
    ("directional:0,1,0:1,1,1:1,0,0", "must look like"),  # no attenuation for directional lights
    ("point:0,1", "position"),
    ("point:0,1,0:2,0,0", "color"),
    ("point:0,1,0:1,1,1:0,0,0", "attenuation"),
    ("point:0,1,0:1,1,1:1,0,0:5", "must look like"),
    ("", "must look like"),
])
def test_parse_light_rejects(text, message):
    with pytest.raises(SceneError, match=message):
        parse_light(text)
