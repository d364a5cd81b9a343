"""The scene model: what to render and how, as SPEC.md's "Scene file" describes it.

A scene is plain frozen dataclasses (:class:`Scene`, :class:`Camera`, :class:`Light`,
:class:`Material`) whose defaults are SPEC.md's numbers. Every dataclass validates itself on
construction, so a ``Scene`` that exists is a valid one, however it was made (file, dict, CLI
overrides, ``dataclasses.replace``). Invalid values raise :class:`~polyshade.errors.SceneError`
with a one-line message that names the key (``material.shininess must be >= 0, got -1``);
files that cannot be read raise :class:`~polyshade.errors.SceneFileError` naming the file.

Conventions: angles are degrees; colours are linear RGB in [0, 1]; a directional light's
``direction`` points *towards* the light and is stored normalised; ``Scene.mesh`` is an
absolute path (a scene file's relative ``mesh`` is relative to the file's folder, any other
relative path to the current directory).
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import numbers
import os
import re
import tomllib
from collections.abc import Mapping, Sequence

from polyshade.camera import MAX_COORDINATE
from dataclasses import InitVar, dataclass

from polyshade.errors import SceneError, SceneFileError

Vector3 = tuple[float, float, float]

MAX_IMAGE_SIZE = 32768  # per side; beyond it the buffers (and 32-bit pixel indices) stop being sane
MODES = ("none", "flat", "gouraud", "phong")
REFLECTIONS = ("phong", "blinn")
NORMALS = ("mean", "area", "angle", "file")
CULLS = ("auto", "back", "none")
LIGHT_TYPES = ("directional", "point")

# SPEC.md's values for the camera keys a camera with `eye` leaves out.
CAMERA_DEFAULTS = {"target": (0.0, 0.0, 0.0), "up": (0.0, 1.0, 0.0), "fov_y": 45.0, "near": 0.1, "far": 100.0}
# Auto-framing: eye distance = r / sin(fov_y / 2) * FRAMING_MARGIN; near >= d * NEAR_MIN_FRACTION.
FRAMING_MARGIN = 1.1
NEAR_MIN_FRACTION = 1e-3
# Smallest bounding radius auto-framing frames (below it the mesh must get an explicit camera).
MIN_FRAMING_RADIUS = 1e-100


# ---------------------------------------------------------------------------------------------
# Value checks shared by the dataclasses, the file loader and the text parsers. `key` is the
# scene key being checked, so that every message names it.

def _show(value) -> str:
    """A short, one-line rendering of a user value for an error message."""
    if isinstance(value, float) or (isinstance(value, tuple) and all(isinstance(x, float) for x in value)):
        values = value if isinstance(value, tuple) else (value,)
        text = ", ".join(format(x, ".15g") for x in values)
        return f"[{text}]" if isinstance(value, tuple) else text
    try:
        text = json.dumps(value) if isinstance(value, (list, dict, str, bool, type(None))) else repr(value)
    except (TypeError, ValueError):  # a list holding something JSON cannot show
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(value) -> bool:
    # bool is an int subclass, but `true` where a number goes is a mistake, not 1.
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _number(value, key: str, *, low=None, high=None, low_open=False, high_open=False) -> float:
    """``value`` as a finite float within [low, high] (or open ends), else SceneError naming ``key``."""
    if not _is_number(value):
        raise SceneError(f"{key} must be a number, got {_show(value)}")
    try:
        number = float(value)
    except OverflowError:  # an int too large for a float
        number = math.inf
    if not math.isfinite(number):
        raise SceneError(f"{key} must be a finite number, got {_show(value)}")
    if low is not None and (number <= low if low_open else number < low):
        raise SceneError(f"{key} must be {'>' if low_open else '>='} {low}, got {_show(value)}")
    if high is not None and (number >= high if high_open else number > high):
        raise SceneError(f"{key} must be {'<' if high_open else '<='} {high}, got {_show(value)}")
    return number


def _integer(value, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise SceneError(f"{key} must be an integer, got {_show(value)}")
    if not 1 <= value <= MAX_IMAGE_SIZE:
        raise SceneError(f"{key} must be between 1 and {MAX_IMAGE_SIZE} (the largest image side), got {value}")
    return int(value)


def _vector(value, key: str) -> Vector3:
    """``value`` (a list, tuple or array of 3 finite numbers) as a tuple of floats."""
    is_sequence = hasattr(value, "__len__") and hasattr(value, "__getitem__")
    if isinstance(value, (str, bytes, Mapping)) or not is_sequence or len(value) != 3:
        raise SceneError(f"{key} must be a list of 3 numbers, got {_show(value)}")
    if not all(_is_number(x) for x in value):
        raise SceneError(f"{key} must be a list of 3 numbers, got {_show(list(value))}")
    vector = tuple(_number(x, f"{key}[{i}]") for i, x in enumerate(value))
    return vector  # type: ignore[return-value]


def _coordinates(value, key: str) -> Vector3:
    """A vector of world coordinates: each within +-MAX_COORDINATE (see there)."""
    vector = _vector(value, key)
    if any(abs(x) > MAX_COORDINATE for x in vector):
        raise SceneError(f"{key} must have coordinates within +-{MAX_COORDINATE:g}, got {_show(vector)}")
    return vector


def _color(value, key: str) -> Vector3:
    color = _vector(value, key)
    if not all(0.0 <= c <= 1.0 for c in color):
        raise SceneError(f"{key} must be 3 numbers in [0, 1] (linear RGB), got {_show(color)}")
    return color


def _choice(value, key: str, options: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in options:
        raise SceneError(f"{key} must be one of {', '.join(options)}; got {_show(value)}")
    return value


def _boolean(value, key: str) -> bool:
    if not isinstance(value, bool):
        raise SceneError(f"{key} must be true or false, got {_show(value)}")
    return value


def _optional(check, value, key: str, *args, **kwargs):
    return None if value is None else check(value, key, *args, **kwargs)


def _norm(v: Sequence[float]) -> float:
    return math.hypot(*v)  # hypot does not overflow for large components


def _cross(a: Sequence[float], b: Sequence[float]) -> Vector3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _is_parallel(a: Sequence[float], b: Sequence[float]) -> bool:
    """True when unit(a) x unit(b) is (nearly) zero: a look-at basis would be degenerate."""
    unit_a = tuple(x / _norm(a) for x in a)
    unit_b = tuple(x / _norm(b) for x in b)
    return _norm(_cross(unit_a, unit_b)) < 1e-9


def _set(obj, name: str, value) -> None:
    object.__setattr__(obj, name, value)  # frozen dataclasses store their canonical form this way


# ---------------------------------------------------------------------------------------------
# The model.

@dataclass(frozen=True)
class Camera:
    """The user's camera: a field is None where the user did not give it.

    With ``eye`` given, the missing keys take SPEC's example values (target [0, 0, 0],
    up [0, 1, 0], fov_y 45 degrees, near 0.1, far 100). Without ``eye`` the camera is
    auto-framed by :func:`resolve_camera`, keeping the keys that are given.
    ``fov_y`` is the vertical field of view in degrees; ``near`` and ``far`` are distances
    along the view direction in world units.
    """

    eye: Vector3 | None = None
    target: Vector3 | None = None
    up: Vector3 | None = None
    fov_y: float | None = None
    near: float | None = None
    far: float | None = None

    def __post_init__(self):
        for name in ("eye", "target"):
            _set(self, name, _optional(_coordinates, getattr(self, name), f"camera.{name}"))
        _set(self, "up", _optional(_vector, self.up, "camera.up"))
        _set(self, "fov_y", _optional(_number, self.fov_y, "camera.fov_y", low=0, high=180, low_open=True, high_open=True))
        _set(self, "near", _optional(_number, self.near, "camera.near", low=0, low_open=True, high=MAX_COORDINATE))
        _set(self, "far", _optional(_number, self.far, "camera.far", low=0, low_open=True, high=MAX_COORDINATE))
        if self.up is not None and _norm(self.up) == 0:
            raise SceneError("camera.up must not be zero")
        if self.eye is not None:
            far_source = "camera.far" if self.far is not None else f"camera.far (default {CAMERA_DEFAULTS['far']:g})"
            _check_view(self._filled(), far_source)
        elif self.near is not None and self.far is not None:
            _check_clip(self.near, self.far)

    def _filled(self) -> ResolvedCamera:
        """The camera with SPEC's example values in the keys left out (only valid with ``eye``)."""
        given = {name: getattr(self, name) for name in CAMERA_DEFAULTS}
        values = {name: CAMERA_DEFAULTS[name] if given[name] is None else given[name] for name in given}
        return ResolvedCamera(eye=self.eye, **values)

    def to_dict(self) -> dict:
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}


@dataclass(frozen=True)
class ResolvedCamera:
    """A complete look-at camera: every field set. ``fov_y`` in degrees (vertical)."""

    eye: Vector3
    target: Vector3
    up: Vector3
    fov_y: float
    near: float
    far: float

    def to_dict(self) -> dict:
        """As a scene file's ``camera`` object, so that a run can be repeated (``--verbose``)."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}


def _check_clip(near: float, far: float, far_source: str = "camera.far") -> None:
    if not far > near:
        raise SceneError(f"{far_source} must be greater than camera.near ({_show(near)}), got {_show(far)}")


def _check_view(camera: ResolvedCamera, far_source: str = "camera.far") -> None:
    view = tuple(t - e for t, e in zip(camera.target, camera.eye))
    if _norm(view) == 0:
        raise SceneError(f"camera.eye must differ from camera.target, both are {_show(camera.eye)}")
    if _is_parallel(camera.up, view):
        raise SceneError(f"camera.up {_show(camera.up)} must not be parallel to the view direction {_show(view)}")
    _check_clip(camera.near, camera.far, far_source)


@dataclass(frozen=True)
class Light:
    """A light. ``directional``: ``direction`` points TOWARDS the light (SPEC: [-1, 1, 1] lights
    from the upper left front) and is normalised to unit length on construction. ``point``:
    ``position`` in world space; ``attenuation`` (kc, kl, kq) scales it by 1 / (kc + kl d + kq d^2)
    at distance d, None meaning no attenuation. ``color`` is linear RGB in [0, 1].

    ``_key`` only names the light in error messages (the loader passes ``lights[2]``).
    """

    type: str
    direction: Vector3 | None = None
    position: Vector3 | None = None
    color: Vector3 = (1.0, 1.0, 1.0)
    attenuation: Vector3 | None = None
    _key: InitVar[str] = "light"

    def __post_init__(self, _key: str):
        _choice(self.type, f"{_key}.type", LIGHT_TYPES)
        _set(self, "color", _color(self.color, f"{_key}.color"))
        needed, unused = ("direction", "position") if self.type == "directional" else ("position", "direction")
        if getattr(self, needed) is None:
            raise SceneError(f"{_key}.{needed} is required for a {self.type} light")
        for name in (unused, "attenuation") if self.type == "directional" else (unused,):
            if getattr(self, name) is not None:
                raise SceneError(f"{_key}.{name} does not apply to a {self.type} light")
        check = _coordinates if needed == "position" else _vector
        _set(self, needed, check(getattr(self, needed), f"{_key}.{needed}"))
        if self.direction is not None:
            length = _norm(self.direction)
            if length == 0:
                raise SceneError(f"{_key}.direction must not be zero")
            # Keep an already unit vector bit for bit, so that normalising is idempotent and
            # to_dict -> load_scene gives back an equal Scene.
            if abs(length - 1.0) > 1e-14:
                _set(self, "direction", tuple(x / length for x in self.direction))
        if self.attenuation is not None:
            attenuation = _vector(self.attenuation, f"{_key}.attenuation")
            if min(attenuation) < 0 or max(attenuation) == 0:
                raise SceneError(f"{_key}.attenuation [kc, kl, kq] must be >= 0 and not all zero, got {_show(attenuation)}")
            _set(self, "attenuation", attenuation)

    def to_dict(self) -> dict:
        data = {"type": self.type}
        data.update({name: _plain(getattr(self, name)) for name in ("direction", "position", "color", "attenuation")
                     if getattr(self, name) is not None})
        return data


@dataclass(frozen=True)
class Material:
    """Phong material: ``color`` linear RGB in [0, 1]; ka, kd, ks >= 0; ``shininess`` >= 0."""

    color: Vector3 = (0.9, 0.5, 0.2)
    ka: float = 0.2
    kd: float = 0.7
    ks: float = 0.5
    shininess: float = 32.0

    def __post_init__(self):
        _set(self, "color", _color(self.color, "material.color"))
        for name in ("ka", "kd", "ks", "shininess"):
            _set(self, name, _number(getattr(self, name), f"material.{name}", low=0))

    def to_dict(self) -> dict:
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}


DEFAULT_LIGHTS = (Light("directional", direction=(-1.0, 1.0, 1.0), color=(1.0, 1.0, 1.0)),)

# CLI flags that set one key of a nested object (`--eye 0,0,3`, `--ks 0.8`).
CAMERA_FLAT_KEYS = ("eye", "target", "up", "fov_y", "near", "far")
MATERIAL_FLAT_KEYS = ("color", "ka", "kd", "ks", "shininess")


@dataclass(frozen=True)
class Scene:
    """Everything a render needs besides the mesh itself. Defaults are SPEC.md's.

    ``mesh`` is an absolute path, or None (the CLI then uses the bundled default mesh).
    ``crease_angle`` is in degrees, None = off. See SPEC.md for what each option does.
    Beyond SPEC: ``wireframe`` overlays the drawn triangles' edges (``wireframe_color``, linear RGB;
    ``wireframe_width`` in pixels, depth-tested against the surface); ``vertex_colors`` takes the
    surface colour from the mesh's per-vertex colours instead of ``material.color``.
    """

    mesh: str | None = None
    width: int = 800
    height: int = 600
    mode: str = "phong"
    camera: Camera = Camera()
    lights: tuple[Light, ...] = DEFAULT_LIGHTS
    ambient: Vector3 = (1.0, 1.0, 1.0)
    material: Material = Material()
    reflection: str = "phong"
    background: Vector3 = (0.0, 0.0, 0.0)
    normals: str = "mean"
    crease_angle: float | None = None
    cull: str = "auto"
    perspective_correct: bool = True
    srgb: bool = False
    wireframe: bool = False
    wireframe_color: Vector3 = (1.0, 1.0, 1.0)
    wireframe_width: float = 1.0   # pixels
    vertex_colors: bool = False    # use the mesh's vertex colours instead of material.color

    def __post_init__(self):
        if self.mesh is not None:
            if not isinstance(self.mesh, (str, os.PathLike)) or not os.fspath(self.mesh):
                raise SceneError(f"mesh must be a non-empty path, got {_show(self.mesh)}")
            _set(self, "mesh", os.path.abspath(os.fspath(self.mesh)))
        _set(self, "width", _integer(self.width, "width"))
        _set(self, "height", _integer(self.height, "height"))
        _choice(self.mode, "mode", MODES)
        _choice(self.reflection, "reflection", REFLECTIONS)
        _choice(self.normals, "normals", NORMALS)
        _choice(self.cull, "cull", CULLS)
        if not isinstance(self.camera, Camera):
            raise SceneError(f"camera must be a Camera, got {_show(self.camera)}")
        if not isinstance(self.material, Material):
            raise SceneError(f"material must be a Material, got {_show(self.material)}")
        if isinstance(self.lights, Light) or not isinstance(self.lights, Sequence) or \
                not all(isinstance(light, Light) for light in self.lights):
            raise SceneError(f"lights must be a sequence of Light, got {_show(self.lights)}")
        _set(self, "lights", tuple(self.lights))
        _set(self, "ambient", _color(self.ambient, "ambient"))
        _set(self, "background", _color(self.background, "background"))
        _set(self, "crease_angle", _optional(_number, self.crease_angle, "crease_angle", low=0, high=180))
        _set(self, "wireframe_color", _color(self.wireframe_color, "wireframe_color"))
        _set(self, "wireframe_width", _number(self.wireframe_width, "wireframe_width", low=0, low_open=True, high=64))
        for name in ("perspective_correct", "srgb", "wireframe", "vertex_colors"):
            _boolean(getattr(self, name), name)

    def with_overrides(self, **values) -> Scene:
        """A copy with command-line values applied, validated again. A value of None means the
        flag was not given. Keys: any Scene field (``camera`` and ``material`` as an instance or
        a dict that replaces the whole object, ``lights`` as Lights or dicts), or one key of the
        camera (eye, target, up, fov_y, near, far) or material (color, ka, kd, ks, shininess).
        A relative ``mesh`` is relative to the current directory."""
        values = {key: value for key, value in values.items() if value is not None}
        scene_keys = [f.name for f in dataclasses.fields(self)]
        for key in values:
            if key not in scene_keys + list(CAMERA_FLAT_KEYS + MATERIAL_FLAT_KEYS):
                _unknown_key(key, "", scene_keys + list(CAMERA_FLAT_KEYS + MATERIAL_FLAT_KEYS), what="override")
        camera = _nested(values.pop("camera", self.camera), Camera, "camera")
        material = _nested(values.pop("material", self.material), Material, "material")
        camera = dataclasses.replace(camera, **{k: values.pop(k) for k in CAMERA_FLAT_KEYS if k in values})
        material = dataclasses.replace(material, **{k: values.pop(k) for k in MATERIAL_FLAT_KEYS if k in values})
        if "lights" in values:
            lights = values["lights"]
            lights = (lights,) if isinstance(lights, (Light, Mapping)) else lights
            values["lights"] = _lights(lights)
        return dataclasses.replace(self, camera=camera, material=material, **values)

    def to_dict(self) -> dict:
        """The scene as a JSON-serialisable dict (a scene file) that load_scene turns back into
        an equal Scene. Keys that are None (mesh, crease_angle, camera keys) are left out."""
        data = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            if f.name == "lights":
                data["lights"] = [light.to_dict() for light in value]
            elif isinstance(value, (Camera, Material)):
                data[f.name] = value.to_dict()
            else:
                data[f.name] = _plain(value)
        return data


def _plain(value):
    return list(value) if isinstance(value, tuple) else value


# ---------------------------------------------------------------------------------------------
# Building the model from parsed data (a JSON/TOML document or a dict).

SCENE_KEYS = tuple(f.name for f in dataclasses.fields(Scene))
CAMERA_KEYS = tuple(f.name for f in dataclasses.fields(Camera))
MATERIAL_KEYS = tuple(f.name for f in dataclasses.fields(Material))
LIGHT_KEYS = {"directional": ("type", "direction", "color"), "point": ("type", "position", "color", "attenuation")}


def _unknown_key(name, prefix: str, allowed: Sequence[str], what: str = "key", note: str = ""):
    """Raise for an unknown key (usually a typo): name it with its path, guess, list the allowed."""
    guess = difflib.get_close_matches(str(name), allowed, n=1)
    hint = f" (did you mean '{prefix}{guess[0]}'?)" if guess else ""
    raise SceneError(f"unknown {what} '{prefix}{name}'{note}{hint}; allowed: {', '.join(allowed)}")


def _object(value, key: str, allowed: Sequence[str], note: str = "") -> dict:
    """``value`` checked to be a mapping holding only ``allowed`` keys; ``key`` is its path."""
    if not isinstance(value, Mapping):
        raise SceneError(f"{key} must be an object, got {_show(value)}")
    prefix = "" if key == "scene" else f"{key}."
    for name in value:
        if name not in allowed:
            _unknown_key(name, prefix, allowed, note=note)
    return dict(value)


def _nested(value, cls, key: str):
    """A Camera/Material from an instance or a dict of its keys."""
    if isinstance(value, cls):
        return value
    return cls(**_object(value, key, tuple(f.name for f in dataclasses.fields(cls))))


def _lights(value) -> tuple[Light, ...]:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
        raise SceneError(f"lights must be a list of light objects, got {_show(value)}")
    lights = []
    for index, item in enumerate(value):
        key = f"lights[{index}]"
        if isinstance(item, Light):
            lights.append(item)
            continue
        if not isinstance(item, Mapping):
            raise SceneError(f"{key} must be an object, got {_show(item)}")
        if "type" not in item:
            raise SceneError(f"{key}.type is required: one of {', '.join(LIGHT_TYPES)}")
        light_type = _choice(item["type"], f"{key}.type", LIGHT_TYPES)
        data = _object(item, key, LIGHT_KEYS[light_type], note=f" for a {light_type} light")
        lights.append(Light(**data, _key=key))
    return tuple(lights)


def _scene_from_dict(data: Mapping, base_folder: str) -> Scene:
    data = _object(data, "scene", SCENE_KEYS)
    # JSON has null, TOML has not: null in an optional key means "not given".
    data = {key: value for key, value in data.items() if value is not None}
    if "mesh" in data:
        mesh = data["mesh"]
        if not isinstance(mesh, str) or not mesh:
            raise SceneError(f"mesh must be a non-empty path string, got {_show(mesh)}")
        data["mesh"] = os.path.join(base_folder, mesh)  # an absolute mesh path stays as it is
    if "camera" in data:
        camera = {k: v for k, v in _object(data["camera"], "camera", CAMERA_KEYS).items() if v is not None}
        data["camera"] = Camera(**camera)
    if "material" in data:
        data["material"] = Material(**_object(data["material"], "material", MATERIAL_KEYS))
    if "lights" in data:
        data["lights"] = _lights(data["lights"])
    return Scene(**data)


def _reject_duplicates(pairs):
    keys = [key for key, _ in pairs]
    for key in keys:
        if keys.count(key) > 1:
            raise ValueError(f"duplicate key '{key}'")
    return dict(pairs)


def _read_scene_file(path: str) -> dict:
    extension = os.path.splitext(path)[1].lower()
    if extension not in (".json", ".toml"):
        raise SceneFileError(f"scene file '{path}': unknown extension '{extension}' (use .json or .toml)")
    if os.path.isdir(path):
        raise SceneFileError(f"scene file '{path}' is a directory")
    try:
        with open(path, "rb") as stream:
            text = stream.read().decode("utf-8-sig")
    except FileNotFoundError:
        raise SceneFileError(f"scene file '{path}' not found") from None
    except OSError as error:
        raise SceneFileError(f"scene file '{path}' cannot be read: {error.strerror or error}") from None
    except UnicodeDecodeError as error:
        raise SceneFileError(f"scene file '{path}' is not UTF-8 text (byte {error.start})") from None
    try:
        if extension == ".json":
            data = json.loads(text, object_pairs_hook=_reject_duplicates)
        else:
            data = tomllib.loads(text)
    except json.JSONDecodeError as error:
        raise SceneFileError(f"scene file '{path}': invalid JSON at line {error.lineno}, column {error.colno}: "
                             f"{error.msg}") from None
    except tomllib.TOMLDecodeError as error:  # its message ends "(at line L, column C)"
        raise SceneFileError(f"scene file '{path}': invalid TOML: {error}") from None
    except ValueError as error:  # a duplicate key
        raise SceneFileError(f"scene file '{path}': {error}") from None
    if not isinstance(data, dict):
        raise SceneFileError(f"scene file '{path}': the top level must be an object, got {type(data).__name__}")
    return data


def load_scene(source=None) -> Scene:
    """The validated Scene of ``source``: a path (str or PathLike) to a ``.json`` or ``.toml``
    scene file, a dict with the same keys (a relative ``mesh`` is then relative to the current
    directory), or None for SPEC's defaults.

    Raises SceneFileError (naming the file) when the file cannot be read or parsed, and
    SceneError (naming the key, prefixed by the file) for an invalid value.
    """
    if source is None:
        return Scene()
    if isinstance(source, Mapping):
        return _scene_from_dict(source, os.getcwd())
    if not isinstance(source, (str, os.PathLike)):
        raise SceneError(f"a scene is a path, a dict or None, got {type(source).__name__}")
    path = os.fspath(source)
    data = _read_scene_file(path)
    try:
        return _scene_from_dict(data, os.path.dirname(os.path.abspath(path)))
    except SceneError as error:
        raise SceneError(f"{path}: {error}") from None


# ---------------------------------------------------------------------------------------------
# Auto-framing.

def resolve_camera(camera: Camera, bounds_min, bounds_max) -> ResolvedCamera:
    """The complete camera for a mesh whose axis-aligned bounding box is [bounds_min, bounds_max].

    With ``camera.eye`` given, the missing keys take SPEC's example values. Otherwise SPEC's
    auto-framing, keeping every key the camera gives:

    - target: the box centre (a given target is kept);
    - up: +y (a given up is kept);
    - eye: from the target along the unit vector closest to +z that is orthogonal to up (+z
      projected on the plane orthogonal to up). When up is parallel to z, -y is used instead,
      the "front" view of a z-up world;
    - r: the bounding sphere radius, half the box diagonal. With a given target away from the
      centre, r grows by that offset so the sphere around the target still holds the whole box
      (with target = centre this is SPEC's r). A degenerate box (a single point, or thinner than
      float64 resolves at its position) uses r = max(1, 1e-6 * largest |centre| coordinate);
    - distance d = r / sin(fov_y / 2) * 1.1, fov_y in degrees (45 unless given);
    - near = max(d - 2r, d * 1e-3), far = d + 2r, unless given.
    """
    if camera.eye is not None:
        return camera._filled()
    low = _vector(tuple(float(x) for x in bounds_min), "bounds_min")
    high = _vector(tuple(float(x) for x in bounds_max), "bounds_max")
    if any(a > b for a, b in zip(low, high)):
        raise ValueError(f"bounds_min {low} exceeds bounds_max {high}")
    centre = tuple((a + b) / 2 for a, b in zip(low, high))
    radius = _norm([b - a for a, b in zip(low, high)]) / 2
    largest_coordinate = max(abs(c) for c in centre)
    if radius <= 1e-12 * largest_coordinate or radius == 0.0:
        radius = max(1.0, 1e-6 * largest_coordinate)
    elif radius < MIN_FRAMING_RADIUS:
        # Was framed as r = 1, which silently gave an empty image of a mesh of size 1e-120 at the
        # origin (tests/test_stress_scale.py); a clear error is better.
        raise SceneError(f"cannot auto-frame a mesh this small (bounding radius {radius:.3g} < "
                         f"{MIN_FRAMING_RADIUS:g}): give camera.eye, or rescale the mesh")
    target = camera.target if camera.target is not None else centre
    radius += _norm([t - c for t, c in zip(target, centre)])
    up = camera.up if camera.up is not None else CAMERA_DEFAULTS["up"]
    fov_y = camera.fov_y if camera.fov_y is not None else CAMERA_DEFAULTS["fov_y"]

    unit_up = tuple(x / _norm(up) for x in up)
    backwards = _project_out((0.0, 0.0, 1.0), unit_up)
    if _norm(backwards) < 1e-6:  # up is parallel to z: no direction is closest to +z
        backwards = _project_out((0.0, -1.0, 0.0), unit_up)
    backwards = tuple(x / _norm(backwards) for x in backwards)

    distance = radius / math.sin(math.radians(fov_y) / 2) * FRAMING_MARGIN
    eye = tuple(t + distance * b for t, b in zip(target, backwards))
    near = camera.near if camera.near is not None else max(distance - 2 * radius, distance * NEAR_MIN_FRACTION)
    far = camera.far if camera.far is not None else distance + 2 * radius
    if not all(math.isfinite(x) for x in (*eye, near, far)) or eye == target:
        raise SceneError(f"cannot auto-frame a mesh with bounds {_show(low)} to {_show(high)}: give camera.eye")
    _check_clip(near, far, "camera.far" if camera.far is not None else "the auto-framed far plane (give camera.far)")
    return ResolvedCamera(eye=eye, target=target, up=up, fov_y=fov_y, near=near, far=far)


def _project_out(v: Vector3, unit: Vector3) -> Vector3:
    """v minus its component along the unit vector ``unit``."""
    along = sum(a * b for a, b in zip(v, unit))
    return tuple(a - along * b for a, b in zip(v, unit))


# ---------------------------------------------------------------------------------------------
# Command-line mini-syntax.

def _split_numbers(text, key: str, what: str) -> list:
    if not isinstance(text, str):
        raise SceneError(f"{key} must be text like {what}, got {_show(text)}")
    parts = text.split(",")
    try:
        return [float(part) for part in parts]
    except ValueError:
        raise SceneError(f"{key} must look like {what}, got {_show(text)}") from None


def parse_size(text, key: str = "size") -> tuple[int, int]:
    """``"800x600"`` -> (800, 600): width x height in pixels, each 1..32768."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text, re.ASCII) if isinstance(text, str) else None
    if match is None:
        raise SceneError(f"{key} must look like WIDTHxHEIGHT (e.g. 800x600), got {_show(text)}")
    return _integer(int(match[1]), f"{key} width"), _integer(int(match[2]), f"{key} height")


def parse_vector(text, key: str = "vector") -> Vector3:
    """``"0,0,3"`` -> (0.0, 0.0, 3.0): three finite numbers separated by commas."""
    components = _split_numbers(text, key, "X,Y,Z (e.g. 0,0,3)")
    if len(components) != 3:
        raise SceneError(f"{key} must look like X,Y,Z (e.g. 0,0,3), got {_show(text)}")
    return _vector(components, key)


def parse_color(text, key: str = "color") -> Vector3:
    """``"0.9,0.5,0.2"`` (linear RGB in [0, 1]) or ``"#e6801a"`` (each byte / 255) -> a tuple."""
    if isinstance(text, str) and text.strip().startswith("#"):
        digits = text.strip()[1:]
        if len(digits) != 6 or any(c not in "0123456789abcdefABCDEF" for c in digits):
            raise SceneError(f"{key} must look like R,G,B or #rrggbb, got {_show(text)}")
        return tuple(int(digits[i:i + 2], 16) / 255.0 for i in (0, 2, 4))  # type: ignore[return-value]
    channels = _split_numbers(text, key, "R,G,B (e.g. 0.9,0.5,0.2) or #rrggbb")
    if len(channels) != 3:
        raise SceneError(f"{key} must look like R,G,B (e.g. 0.9,0.5,0.2) or #rrggbb, got {_show(text)}")
    return _color(channels, key)


LIGHT_SYNTAX = "directional:DX,DY,DZ[:R,G,B] or point:X,Y,Z[:R,G,B][:KC,KL,KQ]"


def parse_light(text, key: str = "light") -> Light:
    """A light from the command line's mini-syntax::

        directional:DX,DY,DZ[:R,G,B]          direction towards the light, e.g. directional:-1,1,1
        point:X,Y,Z[:R,G,B][:KC,KL,KQ]        position; colour; attenuation 1/(kc + kl d + kq d^2)

    The colour may be #rrggbb, and may be left empty (white) before an attenuation:
    ``point:0,2,2::1,0,0.25``.
    """
    parts = text.split(":") if isinstance(text, str) else []
    light_type = parts[0].strip().lower() if parts else ""
    most_parts = {"directional": 3, "point": 4}.get(light_type, 0)
    if not 2 <= len(parts) <= most_parts:
        raise SceneError(f"{key} must look like {LIGHT_SYNTAX}, got {_show(text)}")
    vector = parse_vector(parts[1], f"{key} {'direction' if light_type == 'directional' else 'position'}")
    color = parse_color(parts[2], f"{key} color") if len(parts) > 2 and parts[2].strip() else (1.0, 1.0, 1.0)
    attenuation = parse_vector(parts[3], f"{key} attenuation") if len(parts) > 3 else None
    if light_type == "directional":
        return Light("directional", direction=vector, color=color, _key=key)
    return Light("point", position=vector, color=color, attenuation=attenuation, _key=key)
