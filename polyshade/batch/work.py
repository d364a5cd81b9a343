"""The work itself, the same on every executor: `run_job` (the items of one mesh file) and
`render_item` (one item in, one result record out). Runs in worker processes, so it imports
everything it needs itself and touches no driver state.

Resumability. Each output has a sidecar, NAME.polyshade.json, holding the item's content hash:
sha256 of (format tag, polyshade version, sha256 of the mesh file's bytes, the effective scene as
canonical JSON, the output format). An item is skipped when its output exists, its sidecar's hash
equals the item's hash and the output's bytes still have the sha256 the sidecar recorded. Writing
order, so that a kill at any instant leaves nothing that a later run would trust wrongly:

    1. remove the old sidecar (the old image is no longer vouched for)
    2. write the image: temporary file in the same folder, fsync, os.replace (atomic)
    3. write the sidecar the same way

A kill between 1 and 3 leaves at most an image without a sidecar (rendered again next time) and a
temporary .polyshade-*.tmp file (removed by the next run, see run.py).
"""
from __future__ import annotations

import hashlib
import json
import os
import socket
import tempfile
import threading
import time

from .plan import SIDECAR_SUFFIX, TEMP_PREFIX

HASH_FORMAT = "polyshade-batch/1"
# One render at a time per process: a Dask worker runs several tasks in threads, and Numba's
# workqueue threading layer (the fallback when neither OpenMP nor TBB is present) does not allow
# concurrent parallel launches. Reading, hashing and encoding still overlap between threads.
_RENDER_LOCK = threading.Lock()
_WARM = {"done": False, "seconds": 0.0}


def warm_up():
    """Compile or load from the cache every kernel a batch uses, once per process (worker initializer,
    Dask worker plugin, or lazily before the first render). Returns the seconds it took (0 when warm)."""
    with _RENDER_LOCK:
        if _WARM["done"]:
            return 0.0
        started = time.perf_counter()
        from .. import data, pipeline
        from ..image import to_output
        from ..mesh import load_mesh
        from ..scene import Scene

        mesh = load_mesh(data.default_mesh_path())
        for mode in ("none", "flat", "gouraud", "phong"):
            frame = pipeline.render_frame(mesh, Scene(width=16, height=12, mode=mode))
            to_output(frame.intensity, frame.coverage)
        _WARM["done"] = True
        _WARM["seconds"] = time.perf_counter() - started
        return _WARM["seconds"]


def scene_json(scene):
    """The canonical JSON text of a scene dict: what the hash covers."""
    return json.dumps(scene, sort_keys=True, separators=(",", ":"), allow_nan=False)


def item_hash(mesh_sha256, scene, output_path, version=None):
    """The content hash of an item: mesh bytes (by their sha256), effective scene, polyshade version,
    output format (the extension decides PNG/JPEG/.npy)."""
    from .. import __version__

    h = hashlib.sha256()
    for part in (HASH_FORMAT, version or __version__, mesh_sha256, scene_json(scene),
                 os.path.splitext(output_path)[1].lower()):
        h.update(part.encode("utf-8"))
        h.update(b"\0")
    return h.hexdigest()


def sidecar_path(output_path):
    return output_path + SIDECAR_SUFFIX


def read_sidecar(output_path):
    """The sidecar's dict, or None when it is missing or unreadable (then the item is not current)."""
    try:
        with open(sidecar_path(output_path), "rb") as f:
            data = json.loads(f.read().decode("utf-8"))
        return data if isinstance(data, dict) else None
    except (OSError, ValueError):
        return None


def _file_sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def is_current(output_path, expected_hash):
    """True when output_path exists, its sidecar records expected_hash, and its bytes are the ones the
    sidecar vouches for (a truncated or replaced image is not current)."""
    sidecar = read_sidecar(output_path)
    if sidecar is None or sidecar.get("hash") != expected_hash:
        return False
    try:
        return (os.path.getsize(output_path) == sidecar.get("output_bytes")
                and _file_sha256(output_path) == sidecar.get("output_sha256"))
    except OSError:
        return False


def write_atomic(path, data):
    """Write bytes to path whole or not at all: temporary file beside it, fsync, os.replace."""
    folder = os.path.dirname(path)
    fd, tmp = tempfile.mkstemp(prefix=TEMP_PREFIX, suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _record(item, status, started, **extra):
    record = {"index": item.index, "name": item.name, "mesh": item.mesh, "mode": item.mode,
              "status": status, "error": None, "seconds": round(time.perf_counter() - started, 4),
              "worker": f"{socket.gethostname()}:{os.getpid()}"}
    record.update(extra)
    return record


def failed_record(item, error, seconds=0.0):
    """The record of an item that failed before or outside render_item (planning, a dead worker)."""
    return {"index": item.index, "name": item.name, "mesh": item.mesh, "mode": item.mode,
            "status": "failed", "error": error, "seconds": seconds, "worker": None}


def _one_line(exc):
    from ..errors import PolyshadeError

    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if isinstance(exc, PolyshadeError) else f"{type(exc).__name__}: {text}"


class _MeshSource:
    """A mesh file read once: its bytes' sha256 for the hash, and the Mesh loaded only if an item
    needs rendering (a resumed batch whose outputs are current never parses a mesh)."""

    def __init__(self, path):
        self.path = path
        self._mesh = None
        self._error = None
        try:
            with open(path, "rb") as f:
                self.sha256 = hashlib.sha256(f.read()).hexdigest()
        except FileNotFoundError:
            self.sha256, self._error = None, f"{path}: no such file"
        except IsADirectoryError:
            self.sha256, self._error = None, f"{path}: is a directory, not a mesh file"
        except OSError as exc:
            self.sha256, self._error = None, f"{path}: cannot be read ({exc.strerror or exc})"

    def mesh(self):
        if self._error is not None:
            raise _ItemFailure(self._error)
        if self._mesh is None:
            from ..mesh import load_mesh

            try:
                self._mesh = load_mesh(self.path)
            except Exception as exc:
                self._error = _one_line(exc)
                raise _ItemFailure(self._error) from None
        return self._mesh


class _ItemFailure(Exception):
    pass


def render_item(item, force=False, threads=None, source=None):
    """Render one item (plan.Item) unless its output is current; never raises for a bad item.

    Returns the result record (a JSON-ready dict): index, name, mesh, mode, status ('done', 'skipped'
    or 'failed'), error (one line, or None), seconds, worker (host:pid), hash. `source` is the item's
    mesh file already read (run_job shares it between the items of one mesh); `threads` is Numba's
    thread count for the render (None: Numba's default, all cores).
    """
    started = time.perf_counter()
    source = source if source is not None else _MeshSource(item.mesh)
    try:
        if source.sha256 is None:
            source.mesh()  # raises the read error
        digest = item_hash(source.sha256, item.scene, item.output)
        if not force and is_current(item.output, digest):
            return _record(item, "skipped", started, hash=digest)
        mesh = source.mesh()
        return _render(item, mesh, digest, source.sha256, threads, started)
    except _ItemFailure as exc:
        return _record(item, "failed", started, error=str(exc))
    except Exception as exc:  # one bad item must not stop a batch of thousands
        return _record(item, "failed", started, error=_one_line(exc))


def _render(item, mesh, digest, mesh_sha256, threads, started):
    from .. import __version__, pipeline
    from ..image import encode, output_kind, to_output
    from ..scene import load_scene

    scene = load_scene(dict(item.scene))
    kind = output_kind(item.output)
    warmup = 0.0 if _WARM["done"] else warm_up()
    folder = os.path.dirname(item.output)
    os.makedirs(folder, exist_ok=True)
    try:
        os.unlink(sidecar_path(item.output))  # 1. the old image is no longer vouched for
    except FileNotFoundError:
        pass
    with _RENDER_LOCK:
        frame = pipeline.render_frame(mesh, scene, threads=threads)
    image = to_output(frame.intensity, frame.coverage, float_output=(kind == "float"), srgb=scene.srgb)
    data = encode(image, item.output)
    write_atomic(item.output, data)  # 2. the image, whole
    sidecar = {"format": HASH_FORMAT, "hash": digest, "polyshade": __version__, "mesh": item.mesh,
               "mesh_sha256": mesh_sha256, "scene": item.scene,
               "output_bytes": len(data), "output_sha256": hashlib.sha256(data).hexdigest()}
    write_atomic(sidecar_path(item.output), (json.dumps(sidecar, indent=1, sort_keys=True) + "\n").encode())  # 3.
    extra = {"hash": digest}
    if warmup:
        extra["warmup_seconds"] = round(warmup, 4)
    return _record(item, "done", started, **extra)


def run_job(items, force=False, threads=None):
    """The task every executor runs: the items of one mesh file (plan.group_jobs), the file read and
    loaded once for all of them. Returns their records in order. Never raises for a bad item."""
    if not items:
        return []
    source = _MeshSource(items[0].mesh)
    return [render_item(item, force=force, threads=threads, source=source) for item in items]
