"""What the explorer computes for one request: both panes, the error pane, the Gouraud scanline.

:class:`Explorer` holds the mesh (the built-in icosphere, or the MODEL it was given) and the caches
that make a frame cheap enough to follow a slider:

- prepared meshes per (tessellation level, normals, crease angle): a Mesh whose ShadingMesh is
  built once (``Mesh.shading`` caches it), least recently used dropped beyond ``MESH_CACHE``;
- the exact ray-cast sphere's hit points per (camera, image size): lighting them again is all a
  material or light change costs (``polyshade.reference.raycast_sphere`` computes the same image,
  but re-intersects 260,000 rays each time, ~100 ms at 512x512);
- the last few finished frames per parameter set (the page, /api/image.png for each pane, a reload).

Renders are serialised by one lock (Numba already uses every core for one frame). Requests carrying
a ``session`` are coalesced: a request that is still waiting for the lock when a newer request of the
same session arrives is dropped (:class:`Superseded`, HTTP 409), so a client dragging a slider never
waits for a queue of stale frames.
"""
from __future__ import annotations

import base64
import math
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from polyshade.errors import PolyshadeError
from polyshade.heatmap import NEITHER, ONLY_ONE, RAMP_STOPS, ramp_table
from polyshade.image import quantize
from polyshade.kernels.lighting import EVERY_POINT, illuminate_points, material_color, pack_lighting
from polyshade.mesh import Mesh
from polyshade.metrics import image_error
from polyshade.pipeline import render_frame
from polyshade.primitives import icosphere
from polyshade.reference import sphere_hits as reference_sphere_hits
from polyshade.scene import load_scene

from .params import ParamError, Query

MESH_CACHE = 12
SPHERE_CACHE = 4
RESULT_CACHE = 6
SESSION_LIMIT = 256
_ENCODER = ThreadPoolExecutor(max_workers=3, thread_name_prefix="polyshade-png")
FOV_Y = 45.0
# The built-in sphere's camera: SPEC's auto-framing of its bounding sphere (r = 1, fov 45 degrees),
# fixed for every tessellation level so that changing the level does not move the camera.
SPHERE_DISTANCE = 1.0 / math.sin(math.radians(FOV_Y) / 2.0) * 1.1
SPHERE_CAMERA = {"eye": [0.0, 0.0, SPHERE_DISTANCE], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0],
                 "fov_y": FOV_Y, "near": SPHERE_DISTANCE - 2.0, "far": SPHERE_DISTANCE + 2.0}



class Superseded(Exception):
    """A newer request of the same session arrived while this one waited: it is not rendered."""


class Coalescer:
    """Tickets per session: only the newest ticket of a session is still worth rendering."""

    def __init__(self, limit=SESSION_LIMIT):
        self._lock = threading.Lock()
        self._latest = OrderedDict()
        self._limit = limit
        self.issued = 0

    def ticket(self, session: str) -> int:
        with self._lock:
            self.issued += 1
            if session:
                self._latest[session] = self.issued
                self._latest.move_to_end(session)
                while len(self._latest) > self._limit:
                    self._latest.popitem(last=False)
            return self.issued

    def is_latest(self, session: str, ticket: int | None) -> bool:
        if not session or ticket is None:
            return True
        with self._lock:
            latest = self._latest.get(session)
            return latest is None or latest == ticket


def light_direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit vector towards the light: azimuth from +z towards +x, elevation above the xz-plane."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])


def _lru_get(cache, key):
    value = cache.get(key)
    if value is not None:
        cache.move_to_end(key)
    return value


def _lru_put(cache, key, value, limit):
    cache[key] = value
    cache.move_to_end(key)
    while len(cache) > limit:
        cache.popitem(last=False)


def sphere_hits(camera, width, height):
    """The unit sphere's ray-cast hits (polyshade.reference.sphere_hits), read-only for the kernels."""
    points, normals, coverage = reference_sphere_hits((0.0, 0.0, 0.0), 1.0, camera, width, height)
    for array in (points, normals):
        array.flags.writeable = False
    return points, normals, coverage


def heat_map(image, reference, coverage, reference_coverage, scale):
    """(H, W, 3) uint8: polyshade.heatmap's map of uint8 images, through its lookup table (fast)."""
    diff = np.abs(image.astype(np.int16) - reference.astype(np.int16)).max(axis=-1)
    out = ramp_table(scale)[diff]
    out[coverage != reference_coverage] = ONLY_ONE
    out[~coverage & ~reference_coverage] = NEITHER
    return out


def encode_png(image) -> bytes:
    """PNG bytes for the page, with png's fast default (the explorer re-encodes on every change)."""
    from polyshade.png import encode_png as encode

    return encode(image)


def _figures(error) -> dict:
    def number(x):
        if math.isnan(x):
            return None
        return "inf" if math.isinf(x) else round(x, 4)

    return {"mae": number(error.mae), "max_abs": number(error.max_abs), "psnr": number(error.psnr),
            "covered_both": error.covered_both, "only_image": error.only_image,
            "only_reference": error.only_reference}


def _row_values(intensity, coverage, row):
    """Per channel: the row's values in 8-bit units (clamped, unrounded), None where not covered."""
    values = np.clip(intensity[row], 0.0, 1.0) * 255.0
    covered = coverage[row]
    series, derivative = {}, {}
    for index, channel in enumerate("rgb"):
        v = values[:, index]
        series[channel] = [round(float(x), 3) if c else None for x, c in zip(v, covered)]
        d = np.diff(v)
        both = covered[:-1] & covered[1:]
        derivative[channel] = [round(float(x), 3) if c else None for x, c in zip(d, both)]
    return series, derivative


class Explorer:
    """The explorer's state: the mesh, its caches and the render lock. ``model``: a Mesh, or None
    for the built-in icosphere (then the error pane compares with the exact ray-cast sphere)."""

    def __init__(self, model: Mesh | None = None, threads: int | None = None):
        self.model = model
        self.builtin = model is None
        self.threads = threads
        self.render_lock = threading.Lock()
        self.coalescer = Coalescer()
        self._meshes = OrderedDict()
        self._spheres = OrderedDict()
        self._results = OrderedDict()
        self.frames_rendered = 0

    # -- description -------------------------------------------------------------------------
    def describe(self) -> dict:
        if self.builtin:
            return {"builtin": True, "name": "built-in icosphere", "reference": "exact ray-cast sphere"}
        return {"builtin": False, "name": str(self.model.path), "triangles": int(self.model.triangles.shape[0]),
                "vertices": int(self.model.vertices.shape[0]), "reference": "Phong render"}

    # -- caches ------------------------------------------------------------------------------
    def mesh_for(self, query: Query) -> Mesh:
        """The prepared Mesh for (level, normals, crease); its ShadingMesh is built on first use."""
        key = (query.level if self.builtin else None, query.normals, query.crease)
        mesh = _lru_get(self._meshes, key)
        if mesh is None:
            if self.builtin:
                vertices, triangles = icosphere(query.level)
                mesh = Mesh.from_arrays(vertices, triangles, path=f"<icosphere level {query.level}>")
            else:
                m = self.model
                mesh = Mesh.from_arrays(m.vertices, m.triangles, m.file_normals, m.vertex_colors, path=m.path)
            mesh.shading(query.normals, query.crease, orient_outward=True)  # cull = auto
            _lru_put(self._meshes, key, mesh, MESH_CACHE)
        return mesh

    def _sphere(self, camera, width, height):
        key = (tuple(camera.eye), tuple(camera.target), tuple(camera.up), camera.fov_y, camera.near,
               camera.far, width, height)
        hits = _lru_get(self._spheres, key)
        if hits is None:
            hits = sphere_hits(camera, width, height)
            _lru_put(self._spheres, key, hits, SPHERE_CACHE)
        return hits

    def sphere_reference(self, scene, camera):
        """(intensity (H, W, 3), coverage) of the exact unit sphere, lit as `scene` says."""
        points, normals, coverage = self._sphere(camera, scene.width, scene.height)
        material, lights = pack_lighting(scene, np.asarray(camera.eye, dtype=np.float64))
        lit = np.zeros_like(points)
        illuminate_points(points, normals, material_color(material), False, material, lights, False, EVERY_POINT, lit)
        intensity = np.zeros((scene.height * scene.width, 3))
        intensity[coverage.ravel()] = lit
        return intensity.reshape(scene.height, scene.width, 3), coverage

    # -- scenes ------------------------------------------------------------------------------
    def scene_for(self, query: Query, mesh: Mesh, mode: str):
        if self.builtin:
            centre, radius, camera = np.zeros(3), 1.0, SPHERE_CAMERA
        else:
            low, high = mesh.bounds
            centre, radius, camera = (low + high) / 2.0, float(np.linalg.norm(high - low) / 2.0) or 1.0, {}
        direction = light_direction(query.azimuth, query.elevation)
        if query.light_type == "directional":
            light = {"type": "directional", "direction": direction.tolist()}
        else:
            light = {"type": "point", "position": (centre + query.distance * radius * direction).tolist()}
        light["color"] = list(query.light_color)
        data = {
            "width": query.width, "height": query.height, "mode": mode, "lights": [light],
            "material": {"color": list(query.color), "ka": query.ka, "kd": query.kd, "ks": query.ks,
                         "shininess": query.shininess},
            "reflection": query.reflection, "normals": query.normals, "crease_angle": query.crease,
            "perspective_correct": query.interpolation == "perspective",
        }
        if camera:
            data["camera"] = camera
        return load_scene(data)

    def _render(self, mesh, scene):
        started = time.perf_counter()
        frame = render_frame(mesh, scene, threads=self.threads)
        self.frames_rendered += 1
        return frame, (time.perf_counter() - started) * 1000.0

    # -- a frame -----------------------------------------------------------------------------
    def frame(self, query: Query, ticket: int | None = None) -> dict:
        """Everything the page shows for `query` (images as PNG bytes under "png"). Raises Superseded
        when a newer request of the query's session arrived while this one waited, ParamError when
        the parameters cannot be rendered (e.g. normals = file on a mesh without file normals)."""
        with self.render_lock:
            if not self.coalescer.is_latest(query.session, ticket):
                raise Superseded()
            key = query.key()
            cached = _lru_get(self._results, key)
            if cached is not None:
                return cached
            try:
                result = self._compute(query)
            except PolyshadeError as error:
                raise ParamError(str(error)) from None
            _lru_put(self._results, key, result, RESULT_CACHE)
            return result

    def _compute(self, query: Query) -> dict:
        started = time.perf_counter()
        mesh = self.mesh_for(query)
        prepare_ms = (time.perf_counter() - started) * 1000.0
        frames, panes = {}, []
        for side in ("left", "right"):
            mode = query.values[side]
            scene = self.scene_for(query, mesh, mode)
            frame, ms = self._render(mesh, scene)
            frames[side] = (mode, frame, scene)
            panes.append({"side": side, "mode": mode, "ms": round(ms, 2),
                          "triangles_drawn": frame.stats["triangles_drawn"],
                          "pixels_covered": frame.stats["pixels_covered"]})
        camera = frames["left"][1].camera

        ref_started = time.perf_counter()
        if self.builtin:
            reference_name = "exact ray-cast sphere"
            ref_intensity, ref_coverage = self.sphere_reference(frames["left"][2], camera)
        else:
            reference_name = "Phong render"
            phong = next((f for m, f, _ in frames.values() if m == "phong"), None)
            if phong is None:
                phong, _ = self._render(mesh, self.scene_for(query, mesh, "phong"))
            ref_intensity, ref_coverage = phong.intensity, phong.coverage
        reference_ms = (time.perf_counter() - ref_started) * 1000.0

        ref_8bit = quantize(ref_intensity)
        images = {}
        for pane in panes:
            _, frame, _ = frames[pane["side"]]
            image = quantize(frame.intensity)
            images[pane["side"]] = image
            pane["error"] = _figures(image_error(image, ref_8bit, frame.coverage, ref_coverage))
        of = frames[query.error_of][1]
        heat = heat_map(images[query.error_of], ref_8bit, of.coverage, ref_coverage, query.error_scale)

        # The Gouraud scanline: from a pane that shows Gouraud, else from a render of its own.
        profile_started = time.perf_counter()
        source = next((side for side in ("left", "right") if frames[side][0] == "gouraud"), None)
        if source is not None:
            gouraud = frames[source][1]
        else:
            gouraud, _ = self._render(mesh, self.scene_for(query, mesh, "gouraud"))
            source = "separate render"
        row = query.height // 2 if query.row is None else query.row
        values, derivative = _row_values(gouraud.intensity, gouraud.coverage, row)
        ref_values, ref_derivative = _row_values(ref_intensity, ref_coverage, row)
        profile_ms = (time.perf_counter() - profile_started) * 1000.0

        encode_started = time.perf_counter()
        # zlib releases the GIL: the three PNGs are compressed at the same time.
        png = dict(zip(("left", "right", "error"),
                       _ENCODER.map(encode_png, (images["left"], images["right"], heat))))
        encode_ms = (time.perf_counter() - encode_started) * 1000.0
        return {
            "panes": panes,
            "error": {"of": query.error_of, "mode": frames[query.error_of][0], "reference": reference_name,
                      "scale": query.error_scale, "ms": round(reference_ms, 2),
                      "ramp": RAMP_STOPS.astype(int).tolist(), "only_one": list(ONLY_ONE), "neither": list(NEITHER)},
            "profile": {"row": row, "width": query.width, "source": source, "reference": reference_name,
                        "gouraud": values, "gouraud_derivative": derivative,
                        "reference_values": ref_values, "reference_derivative": ref_derivative},
            "mesh": {"name": mesh.path, "triangles": int(mesh.triangles.shape[0]),
                     "vertices": int(mesh.vertices.shape[0])},
            "camera": camera.to_dict(),
            "timing_ms": {"prepare": round(prepare_ms, 2), "reference": round(reference_ms, 2),
                          "profile": round(profile_ms, 2), "encode": round(encode_ms, 2),
                          "total": round((time.perf_counter() - started) * 1000.0, 2)},
            "png": png,
        }


def frame_json(result: dict) -> dict:
    """The frame as the page receives it: the PNGs as data: URLs in place of bytes."""
    data = {key: value for key, value in result.items() if key != "png"}
    data["panes"] = [dict(pane) for pane in result["panes"]]
    urls = {side: "data:image/png;base64," + base64.b64encode(png).decode("ascii")
            for side, png in result["png"].items()}
    for pane in data["panes"]:
        pane["image"] = urls[pane["side"]]
    data["error"] = dict(result["error"], image=urls["error"])
    return data


def warm_up(explorer: Explorer) -> None:
    """Load (or compile) the kernels of every mode with a small render, so the first slider move is
    fast. Renders only, under the render lock: no PNG is encoded, so a server stopped while this
    runs exits quietly (the encoder pool is shut down at exit and would refuse the work)."""
    from .params import parse_query

    query = parse_query("width=64&height=64")
    mesh = explorer.mesh_for(query)
    for mode in ("gouraud", "phong", "flat", "none"):
        try:
            with explorer.render_lock:
                explorer._render(mesh, explorer.scene_for(query, mesh, mode))
        except PolyshadeError:
            pass
