"""Turntables: a mesh seen turning about the vertical axis through the camera's target.

`orbit(scene, camera, frames, degrees)` gives the scene of each frame: the resolved camera's eye
rotated about the axis through `camera.target` along `camera.up` (world +y by default). Frame k of
N is turned by degrees * k / N, so a 360-degree loop does not repeat its first frame. The model
appears to turn counter-clockwise seen from above (+up): the camera orbits the other way. By default
the lights turn with the camera (a real turntable: the model turns under fixed studio lights, the
highlight stays put); `world_lights=True` keeps them fixed in the world (the lit side turns away).

`render_turntable` renders the frames; the mesh is loaded and prepared once by the caller, and the
kernels compile once per process, so every frame after the first costs only its render.
`encode_animation` writes .gif (Pillow) or .mp4 (imageio's ffmpeg plugin, which
`pip install 'polyshade[video]'` brings), whole or not at all.
"""
import dataclasses
import importlib.util
import math
import os

import numpy as np

from .errors import OutputError
from .image import check_folder

FORMATS = (".gif", ".mp4")
FFMPEG_HINT = "pip install 'polyshade[video]'"


def _rotation(axis, degrees):
    """(3, 3) rotation by `degrees` about the unit vector along `axis` (right-handed)."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    a = math.radians(degrees)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * cross + (1 - math.cos(a)) * cross @ cross


def orbit(scene, camera, frames, degrees=360.0, world_lights=False):
    """The Scene of each of `frames` frames (a list), `camera` being the resolved camera of frame 0."""
    target = np.asarray(camera.target, dtype=np.float64)
    scenes = []
    for k in range(frames):
        # The camera turns by -angle so that the model appears to turn by +angle.
        rot = _rotation(camera.up, -degrees * k / frames)
        eye = target + rot @ (np.asarray(camera.eye) - target)
        cam = camera.to_dict() if k == 0 else dict(camera.to_dict(), eye=[float(x) for x in eye])
        lights = scene.lights
        if not world_lights and k > 0:
            lights = tuple(
                dataclasses.replace(light, direction=tuple(float(x) for x in rot @ np.asarray(light.direction)))
                if light.type == "directional" else
                dataclasses.replace(light, position=tuple(float(x) for x in
                                                          target + rot @ (np.asarray(light.position) - target)))
                for light in scene.lights)
        scenes.append(scene.with_overrides(camera=cam, lights=lights))
    return scenes


def check_output(path):
    """Fail before rendering: a format other than .gif/.mp4, .mp4 without the ffmpeg plugin, a bad folder."""
    ext = os.path.splitext(str(path))[1].lower()
    if ext not in FORMATS:
        raise OutputError(f"{path}: unknown animation format {ext or '(no extension)'!r}; use .gif or .mp4")
    if ext == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise OutputError(f"{path}: writing .mp4 needs imageio's ffmpeg plugin, which is not installed; "
                          f"{FFMPEG_HINT} (or write .gif)")
    check_folder(path)


def render_turntable(mesh, scene, frames, *, degrees=360.0, world_lights=False, ssaa=1, threads=None,
                     progress=None):
    """(frames, H, W, 3) uint8: the turntable's frames. progress() is called after each frame."""
    from .image import quantize, srgb_encode
    from .scene import resolve_camera
    from .supersample import render_filtered

    camera = resolve_camera(scene.camera, *mesh.bounds)
    images = []
    for frame_scene in orbit(scene, camera, frames, degrees, world_lights):
        frame = render_filtered(mesh, frame_scene, ssaa, threads=threads)
        intensity = srgb_encode(frame.intensity) if scene.srgb else frame.intensity
        images.append(quantize(intensity))
        if progress:
            progress()
    return np.stack(images)


def encode_animation(images, path, fps):
    """Write (N, H, W, 3) uint8 `images` to `path` (.gif or .mp4) at `fps` frames per second, atomically."""
    from .atomic import atomic_path, write_bytes

    ext = os.path.splitext(str(path))[1].lower()
    import imageio.v3 as iio

    if ext == ".gif":
        # Pillow's GIF writer keeps a frame's duration in milliseconds; loop=0 repeats forever.
        data = iio.imwrite("<bytes>", images, extension=".gif", plugin="pillow",
                           duration=round(1000.0 / fps), loop=0)
        write_bytes(path, data)
        return
    with atomic_path(path, suffix=".mp4") as tmp:
        try:
            iio.imwrite(tmp, images, extension=".mp4", plugin="FFMPEG", fps=fps, macro_block_size=1)
        except Exception as exc:  # ffmpeg's own failures (codec, odd sizes) as one line
            raise OutputError(f"{path}: ffmpeg could not write the video ({str(exc).strip().splitlines()[0]})") \
                from None
