"""The explorer's request parameters: one table, the validation of a query string against it.

Every parameter of ``/api/frame`` and ``/api/image.png`` is declared once in :data:`PARAMS` (name,
kind, default, range or choices, label, control group). The page builds its controls from this
table (``/api/params``), and :func:`parse_query` checks a query string against it: unknown or
repeated keys, wrong types, values out of range and oversized images raise :class:`ParamError`
with a one-line message naming the parameter; the server answers it with HTTP 400.

Colours are linear RGB, as everywhere in polyshade: ``R,G,B`` in [0, 1] or ``#rrggbb`` (each byte
/ 255, what an ``<input type=color>`` gives). Angles are degrees.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from urllib.parse import parse_qsl

from polyshade.errors import SceneError
from polyshade.scene import MODES, NORMALS, REFLECTIONS, parse_color

MAX_SIDE = 2048            # largest image side the server renders
MIN_SIDE = 16
MAX_LEVEL = 6              # icosphere(6): 81,920 triangles
MAX_QUERY_FIELDS = 64
# Direction of SPEC's default light [-1, 1, 1] as azimuth (from +z towards +x) and elevation.
DEFAULT_AZIMUTH = -45.0
DEFAULT_ELEVATION = math.degrees(math.asin(1.0 / math.sqrt(3.0)))


class ParamError(ValueError):
    """A bad request parameter; the message is one line naming it (the server's HTTP 400 body)."""


@dataclass(frozen=True)
class Param:
    name: str
    kind: str                     # choice | float | int | color | crease | row | token
    default: object
    label: str
    group: str
    low: float | None = None
    high: float | None = None
    step: float | str | None = None
    choices: tuple = ()
    help: str = ""

    def describe(self) -> dict:
        data = {"name": self.name, "kind": self.kind, "default": self.default, "label": self.label,
                "group": self.group, "help": self.help}
        for key in ("low", "high", "step"):
            if getattr(self, key) is not None:
                data[key] = getattr(self, key)
        if self.choices:
            data["choices"] = list(self.choices)
        return data


PARAMS = (
    Param("left", "choice", "gouraud", "left pane", "Panes", choices=MODES, help="shading method of the left pane"),
    Param("right", "choice", "phong", "right pane", "Panes", choices=MODES, help="shading method of the right pane"),
    Param("reflection", "choice", "phong", "reflection", "Material", choices=REFLECTIONS,
          help="specular term: Phong max(R.V,0)^n or Blinn-Phong max(N.H,0)^n"),
    Param("ka", "float", 0.2, "ka (ambient)", "Material", 0.0, 1.0, 0.01),
    Param("kd", "float", 0.7, "kd (diffuse)", "Material", 0.0, 1.0, 0.01),
    Param("ks", "float", 0.5, "ks (specular)", "Material", 0.0, 1.0, 0.01),
    Param("shininess", "float", 32.0, "shininess n", "Material", 0.0, 512.0, 1),
    Param("color", "color", "0.9,0.5,0.2", "material colour", "Material", help="linear RGB: R,G,B or #rrggbb"),
    Param("light_type", "choice", "directional", "light", "Light", choices=("directional", "point")),
    Param("azimuth", "float", DEFAULT_AZIMUTH, "azimuth (deg)", "Light", -180.0, 180.0, "any",
          help="direction towards the light, from +z (the viewer) towards +x"),
    Param("elevation", "float", DEFAULT_ELEVATION, "elevation (deg)", "Light", -90.0, 90.0, "any",
          help="direction towards the light, above the xz-plane"),
    Param("distance", "float", 3.0, "point light distance", "Light", 0.1, 50.0, 0.1,
          help="point light: distance from the mesh centre in mesh radii, along the direction above"),
    Param("light_color", "color", "1,1,1", "light colour", "Light", help="linear RGB: R,G,B or #rrggbb"),
    Param("level", "int", 3, "sphere tessellation level", "Mesh", 0, MAX_LEVEL, 1,
          help="the built-in icosphere: 20 * 4^level triangles (ignored for a MODEL)"),
    Param("normals", "choice", "mean", "vertex normals", "Mesh", choices=NORMALS),
    Param("crease", "crease", "off", "crease angle (deg)", "Mesh", 0.0, 180.0, 0.5,
          help="off, or faces meeting at more than this angle keep separate normals"),
    Param("interpolation", "choice", "perspective", "interpolation", "Mesh", choices=("perspective", "screen"),
          help="perspective-correct (SPEC default) or the lecture's screen-space interpolation"),
    Param("width", "int", 512, "width (px)", "Image", MIN_SIDE, MAX_SIDE, 1),
    Param("height", "int", 512, "height (px)", "Image", MIN_SIDE, MAX_SIDE, 1),
    Param("error_of", "choice", "left", "error pane shows", "Error and Mach bands", choices=("left", "right")),
    Param("error_scale", "float", 16.0, "error colour scale (8-bit units)", "Error and Mach bands", 1.0, 255.0, 1,
          help="the error (8-bit units) drawn at full colour"),
    Param("row", "row", "middle", "scanline", "Error and Mach bands", 0, MAX_SIDE - 1, 1,
          help="image row of the Gouraud intensity plot; middle = height // 2"),
    Param("session", "token", "", "session", "", help="requests of one session are coalesced to the latest"),
)
PARAM_BY_NAME = {p.name: p for p in PARAMS}
# Only for /api/image.png.
PANES = ("left", "right", "error")
_TOKEN = re.compile(r"[A-Za-z0-9_-]{0,64}")
_INTEGER = re.compile(r"[+-]?[0-9]{1,12}")


@dataclass(frozen=True)
class Query:
    """A validated request: every parameter of PARAMS, typed (colours as tuples, crease None = off,
    row None = middle), plus ``pane`` for image requests."""

    values: dict = field(default_factory=dict)
    pane: str | None = None

    def __getattr__(self, name):
        try:
            return self.values[name]
        except KeyError:
            raise AttributeError(name) from None

    def key(self) -> tuple:
        """What the render depends on (the session is not part of it)."""
        return tuple((name, self.values[name]) for name in PARAM_BY_NAME if name != "session")


def _show(text: str) -> str:
    text = repr(text)
    return text if len(text) <= 40 else text[:37] + "..."


def _range_text(param) -> str:
    return f"between {param.low:g} and {param.high:g}"


def _parse_value(param: Param, text: str):
    name = param.name
    if param.kind == "choice":
        if text not in param.choices:
            raise ParamError(f"{name} must be one of {', '.join(param.choices)}; got {_show(text)}")
        return text
    if param.kind == "token":
        if not _TOKEN.fullmatch(text):
            raise ParamError(f"{name} must be up to 64 letters, digits, '-' or '_'; got {_show(text)}")
        return text
    if param.kind == "color":
        try:
            return parse_color(text, key=name)
        except SceneError as error:
            raise ParamError(str(error)) from None
    if param.kind in ("int", "row"):
        if param.kind == "row" and text == "middle":
            return None
        if not _INTEGER.fullmatch(text.strip()):
            raise ParamError(f"{name} must be an integer {_range_text(param)}, got {_show(text)}")
        value = int(text)
        if not param.low <= value <= param.high:
            raise ParamError(f"{name} must be an integer {_range_text(param)}, got {value}")
        return value
    # float, crease
    if param.kind == "crease" and text == "off":
        return None
    try:
        value = float(text)
    except ValueError:
        raise ParamError(f"{name} must be a number {_range_text(param)}"
                         f"{' or off' if param.kind == 'crease' else ''}, got {_show(text)}") from None
    if not math.isfinite(value):
        raise ParamError(f"{name} must be a finite number, got {_show(text)}")
    if not param.low <= value <= param.high:
        raise ParamError(f"{name} must be {_range_text(param)}, got {value:g}")
    return value


def defaults() -> dict:
    """The typed default of every parameter (what an empty query means)."""
    return {p.name: _parse_value(p, str(p.default)) if p.kind not in ("token",) else p.default for p in PARAMS}


def parse_query(query: str, *, image: bool = False) -> Query:
    """The validated Query of a URL query string; ParamError (one line) for anything wrong.

    ``image``: the query is for /api/image.png and takes ``pane`` (left, right or error) too.
    """
    try:
        pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=False,
                          max_num_fields=MAX_QUERY_FIELDS, errors="strict")
    except ValueError as error:  # too many fields
        raise ParamError(f"bad query string: {error}") from None
    except UnicodeDecodeError:
        raise ParamError("bad query string: not UTF-8") from None
    values = defaults()
    seen = set()
    pane = "left" if image else None
    for name, text in pairs:
        if name in seen:
            raise ParamError(f"parameter {_show(name)} is given more than once")
        seen.add(name)
        if image and name == "pane":
            if text not in PANES:
                raise ParamError(f"pane must be one of {', '.join(PANES)}; got {_show(text)}")
            pane = text
            continue
        param = PARAM_BY_NAME.get(name)
        if param is None:
            allowed = [p.name for p in PARAMS] + (["pane"] if image else [])
            raise ParamError(f"unknown parameter {_show(name)}; allowed: {', '.join(allowed)}")
        values[name] = _parse_value(param, text)
    if values["row"] is not None and values["row"] >= values["height"]:
        raise ParamError(f"row must be below the image height {values['height']}, got {values['row']}")
    return Query(values=values, pane=pane)
