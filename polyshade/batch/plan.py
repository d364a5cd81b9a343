"""What a batch renders: inputs (a folder or a manifest) turned into items with safe output names.

Runs in the driver only, before anything is sent to a worker. An item is everything a worker needs,
as plain data: the mesh's absolute path, the effective scene as a dict (``Scene.to_dict()`` without
``mesh``), the output's absolute path. A row that cannot become an item (bad JSON, a bad scene
override, an unsafe or duplicate output name) becomes an item with ``error`` set: it is reported as
failed and never sent.
"""
from __future__ import annotations

import csv
import io
import json
import os
import posixpath
from dataclasses import dataclass, field

from ..errors import PolyshadeError, SceneError

MESH_EXTENSIONS = (".obj", ".ply")
CSV_EXTENSIONS = (".csv",)
JSONL_EXTENSIONS = (".jsonl", ".ndjson", ".json")
# Keys of a manifest row besides scene overrides: the mesh, the output name, a JSON object of overrides.
ROW_KEYS = ("mesh", "output", "scene")
SIDECAR_SUFFIX = ".polyshade.json"   # beside each output: the hash it was rendered from
TEMP_PREFIX = ".polyshade-"          # image.write_image's temporary files, and ours
SUMMARY_NAME = "polyshade-batch.json"
LOCK_NAME = ".polyshade-batch.lock"


class BatchError(PolyshadeError):
    """A batch that cannot start: unreadable or malformed input, no meshes, an unreachable cluster.
    Exit code 1 (a bad option is a SceneError, exit code 2)."""


@dataclass(frozen=True)
class Item:
    """One image to render. Plain data, so it pickles small (a few hundred bytes) for any executor.

    index   position in the input (the summary lists items in this order)
    name    the output's path relative to the output folder, with '/' separators
    mesh    absolute path of the mesh file (workers must see the same path: a shared file system)
    output  absolute path of the image
    scene   the effective scene (Scene.to_dict() without 'mesh'), None when error is set
    source  where the item came from, for messages: 'sub/a.obj' or 'list.csv line 4'
    error   why the item cannot be rendered (found while planning), or None
    """

    index: int
    name: str
    mesh: str
    output: str
    scene: dict | None = field(default=None, hash=False)
    source: str = ""
    error: str | None = None

    @property
    def mode(self):
        return (self.scene or {}).get("mode")


@dataclass
class _Row:
    """A mesh and its overrides as the input gives them, before names and scenes are settled."""

    source: str
    mesh: str | None = None
    output: str | None = None
    overrides: dict = field(default_factory=dict)
    error: str | None = None


# --------------------------------------------------------------------------------------------------
# Inputs


def find_meshes(folder):
    """Every .obj/.ply file under `folder` (recursively), as paths relative to it with '/' separators,
    sorted by their path's components (code-point order), so the order is the same on every machine.
    Hidden folders (.git, ...) are skipped; symbolic links to folders are not followed."""
    found = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        rel_root = os.path.relpath(root, folder)
        for name in sorted(files):
            if os.path.splitext(name)[1].lower() in MESH_EXTENSIONS:
                rel = name if rel_root == "." else os.path.join(rel_root, name)
                found.append(rel.replace(os.sep, "/"))
    return sorted(found, key=lambda rel: rel.split("/"))


def read_rows(input_path):
    """The rows of INPUT: a folder, a single mesh file, a CSV manifest or a JSON-lines manifest."""
    path = os.fspath(input_path)
    if not os.path.exists(path):
        raise BatchError(f"{path}: no such file or folder")
    if os.path.isdir(path):
        meshes = find_meshes(path)
        if not meshes:
            raise BatchError(f"{path}: no .obj or .ply files in this folder (searched recursively)")
        base = os.path.abspath(path)
        return [_Row(source=rel, mesh=os.path.join(base, *rel.split("/"))) for rel in meshes]
    extension = os.path.splitext(path)[1].lower()
    if extension in MESH_EXTENSIONS:
        return [_Row(source=os.path.basename(path), mesh=os.path.abspath(path))]
    if extension not in CSV_EXTENSIONS + JSONL_EXTENSIONS:
        raise BatchError(f"{path}: INPUT must be a folder, a mesh (.obj, .ply) or a manifest "
                         f"(.csv, or JSON lines: .jsonl, .ndjson, .json), got {extension or 'no extension'!r}")
    try:
        with open(path, "rb") as f:
            text = f.read().decode("utf-8-sig")
    except OSError as exc:
        raise BatchError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise BatchError(f"manifest {path}: not UTF-8 text (byte {exc.start})") from None
    rows = _csv_rows(text, path) if extension in CSV_EXTENSIONS else _jsonl_rows(text, path)
    if not rows:
        raise BatchError(f"manifest {path}: no rows")
    if all(row.error for row in rows):
        raise BatchError(f"manifest {path}: no row could be read; the first: {rows[0].error}")
    base = os.path.dirname(os.path.abspath(path))
    for row in rows:  # a relative mesh path is relative to the manifest's folder, as in a scene file
        if row.mesh is not None:
            row.mesh = os.path.join(base, row.mesh)
    return rows


def _override_keys():
    from ..scene import CAMERA_FLAT_KEYS, MATERIAL_FLAT_KEYS, SCENE_KEYS

    return tuple(k for k in SCENE_KEYS if k != "mesh") + CAMERA_FLAT_KEYS + MATERIAL_FLAT_KEYS


def _cell_value(text):
    """A CSV cell: JSON when it parses (64, true, [0,0,3], {"ks": 0}), else the text itself (flat)."""
    try:
        return json.loads(text)
    except ValueError:
        return text


def _csv_rows(text, path):
    name = os.path.basename(path)
    try:
        table = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise BatchError(f"manifest {path}: not CSV: {exc}") from None
    lines = [(number, cells) for number, cells in enumerate(table, start=1) if any(c.strip() for c in cells)]
    if not lines:
        raise BatchError(f"manifest {path}: empty (a header row with a 'mesh' column comes first)")
    header_line, header = lines[0]
    header = [h.strip() for h in header]
    if "mesh" not in header:
        raise BatchError(f"manifest {path}: the header row (line {header_line}) has no 'mesh' column; "
                         f"got {', '.join(header)[:80]}")
    allowed = ROW_KEYS + _override_keys()
    for key in header:
        if key not in allowed:
            raise BatchError(f"manifest {path}: unknown column {key!r}; columns are mesh, output, scene "
                             f"(a JSON object) and scene keys ({', '.join(_override_keys())})")
    if len(set(header)) != len(header):
        raise BatchError(f"manifest {path}: a column appears twice in the header row")
    rows = []
    for number, cells in lines[1:]:
        source = f"{name} line {number}"
        if len(cells) > len(header):
            rows.append(_Row(source, error=f"{source}: {len(cells)} cells, the header has {len(header)}"))
            continue
        record = {key: cells[i].strip() for i, key in enumerate(header) if i < len(cells) and cells[i].strip()}
        if "scene" in record:
            try:
                record["scene"] = json.loads(record["scene"])
            except ValueError as exc:
                rows.append(_Row(source, error=f"{source}: scene is not valid JSON: {exc}"))
                continue
        for key in record:
            if key not in ROW_KEYS:
                record[key] = _cell_value(record[key])
        rows.append(_row_from_record(record, source))
    return rows


def _jsonl_rows(text, path):
    name = os.path.basename(path)
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        source = f"{name} line {number}"
        try:
            record = json.loads(line)
        except ValueError as exc:
            rows.append(_Row(source, error=f"{source}: not valid JSON: {exc}"))
            continue
        if not isinstance(record, dict):
            rows.append(_Row(source, error=f"{source}: must be a JSON object, got {type(record).__name__}"))
            continue
        unknown = [key for key in record if key not in ROW_KEYS + _override_keys()]
        if unknown:
            rows.append(_Row(source, error=f"{source}: unknown key {unknown[0]!r}; keys are mesh, output, "
                                           f"scene (an object) and scene keys"))
            continue
        rows.append(_row_from_record(record, source))
    return rows


def _row_from_record(record, source):
    mesh = record.get("mesh")
    if not isinstance(mesh, str) or not mesh.strip():
        return _Row(source, error=f"{source}: 'mesh' must be a non-empty path")
    output = record.get("output")
    if output is not None and (not isinstance(output, str) or not output.strip()):
        return _Row(source, mesh=mesh, error=f"{source}: 'output' must be a non-empty name")
    scene = record.get("scene", {})
    if not isinstance(scene, dict):
        return _Row(source, mesh=mesh, error=f"{source}: 'scene' must be a JSON object of scene keys")
    overrides = dict(scene)
    overrides.update({k: v for k, v in record.items() if k not in ROW_KEYS})
    if "mesh" in overrides:
        return _Row(source, mesh=mesh, error=f"{source}: the mesh is the row's 'mesh', not a scene override")
    return _Row(source, mesh=mesh, output=output, overrides=overrides)


# --------------------------------------------------------------------------------------------------
# Output names


def check_output_name(name, out_dir):
    """`name` (a path relative to the output folder) normalised with '/' separators, or SceneError when
    it is unsafe: absolute, with '..', a backslash or a control character, a name polyshade uses for its
    own files, an unknown image extension, or a path that leaves `out_dir` through a symbolic link."""
    from ..image import FLOAT_EXTENSIONS, IMAGE_EXTENSIONS

    if not isinstance(name, str) or not name.strip():
        raise SceneError("output name must not be empty")
    if "\\" in name or any(ord(c) < 32 for c in name):
        raise SceneError(f"output name {name!r} must not contain backslashes or control characters")
    if name.startswith("/") or os.path.isabs(name):
        raise SceneError(f"output name {name!r} must be relative to --out, not absolute")
    parts = name.split("/")
    if any(part in ("", ".", "..") for part in parts):
        raise SceneError(f"output name {name!r} must not contain '..', '.' or empty parts (it stays in --out)")
    last = parts[-1]
    if last.startswith(TEMP_PREFIX) or last.endswith(SIDECAR_SUFFIX) or last in (SUMMARY_NAME, LOCK_NAME):
        raise SceneError(f"output name {name!r} is reserved for polyshade's own files")
    extension = posixpath.splitext(last)[1].lower()
    if extension not in set(IMAGE_EXTENSIONS) | FLOAT_EXTENSIONS:
        known = ", ".join(sorted(set(IMAGE_EXTENSIONS) | FLOAT_EXTENSIONS))
        raise SceneError(f"output name {name!r}: unknown image format {extension or '(no extension)'!r}; use one of {known}")
    real_out = os.path.realpath(out_dir)
    real = os.path.realpath(os.path.join(out_dir, *parts))
    if os.path.commonpath([real_out, real]) != real_out:
        raise SceneError(f"output name {name!r} leads outside --out (through a symbolic link)")
    return "/".join(parts)


def _with_mode(name, mode):
    stem, extension = posixpath.splitext(name)
    return f"{stem}.{mode}{extension}"


def _derived_name(row, input_is_folder):
    """The default output name of a row: the mesh's path relative to the input folder (or the mesh's
    file name for a manifest), with .png for its extension."""
    rel = row.source if input_is_folder else os.path.basename(row.mesh)
    return posixpath.splitext(rel)[0] + ".png"


def _settle_names(candidates):
    """Unique names for [(row_index, name, explicit, mesh extension, source)]: an explicit name (a
    manifest's 'output') is kept, and a second use of it is an error; derived names that collide first
    take the mesh's extension ('cow.obj.png', 'cow.ply.png'), then a counter ('cow-2.png').
    Returns {row_index: name, or the SceneError of a duplicate}."""
    result, used = {}, {}
    for index, name, explicit, _, source in candidates:
        if not explicit:
            continue
        if name in used:
            result[index] = SceneError(f"output name {name!r} is already used by {used[name]}")
        else:
            used[name], result[index] = source, name
    derived = [c for c in candidates if not c[2]]
    counts = {}
    for _, name, _, _, _ in derived:
        counts[name] = counts.get(name, 0) + 1
    for index, name, _, extension, source in derived:
        if counts[name] > 1 or name in used:
            stem, image_ext = posixpath.splitext(name)
            name = f"{stem}{extension}{image_ext}"
        base, n = name, 1
        while name in used:
            n += 1
            stem, image_ext = posixpath.splitext(base)
            name = f"{stem}-{n}{image_ext}"
        used[name], result[index] = source, name
    return result


# --------------------------------------------------------------------------------------------------
# The plan


def plan_items(input_path, out_dir, base_scene=None, modes=None):
    """The items of a batch, in input order.

    input_path  a folder (searched recursively for .obj/.ply), a mesh file, or a manifest: CSV with a
                header row, or JSON lines; each row has 'mesh' (relative to the manifest's folder),
                optional 'output' (a name under out_dir) and optional scene overrides, as a 'scene'
                JSON object and/or columns/keys named like scene keys ('mode', 'width', 'ks', ...)
    base_scene  a polyshade.Scene (the --scene file) the overrides apply to; None: SPEC's defaults
    modes       None: one image per row in the scene's mode, named NAME.png; a list of modes: one image
                per row and mode, named NAME.MODE.png
    Raises BatchError when the input as a whole cannot be used; a bad row becomes a failed item.
    """
    from ..scene import Scene

    base_scene = base_scene if base_scene is not None else Scene()
    out_dir = os.path.abspath(os.fspath(out_dir))
    rows = read_rows(input_path)
    input_is_folder = os.path.isdir(os.fspath(input_path))

    candidates = []  # (row index, name, explicit, mesh extension, source)
    for i, row in enumerate(rows):
        if row.error is None:
            explicit = row.output is not None
            name = row.output.strip() if explicit else _derived_name(row, input_is_folder)
            if explicit and posixpath.splitext(name)[1] == "":
                name += ".png"
            candidates.append((i, name, explicit, os.path.splitext(row.mesh)[1].lower(), row.source))
    names = _settle_names(candidates)

    items = []
    for i, row in enumerate(rows):
        error, scene, name = row.error, None, names.get(i)
        if isinstance(name, Exception):
            error, name = f"{row.source}: {name}", None
        if error is None:
            try:
                name = check_output_name(name, out_dir)
                scene = base_scene.with_overrides(**row.overrides) if row.overrides else base_scene
            except Exception as exc:  # a SceneError, or anything a strange override value raises
                error = f"{row.source}: {_one_line(exc)}"
        for mode in (modes or [None]):
            item_name = name
            item_scene = None
            item_error = error
            if error is None:
                item_name = _with_mode(name, mode) if mode else name
                try:
                    item_scene = (scene.with_overrides(mode=mode) if mode else scene).to_dict()
                except Exception as exc:
                    item_error = f"{row.source}: {_one_line(exc)}"
                item_scene.pop("mesh", None) if item_scene else None
            display = item_name or (_with_mode(row.source, mode) if mode else row.source)
            output = os.path.join(out_dir, *item_name.split("/")) if item_name else ""
            items.append(Item(index=len(items), name=display, mesh=row.mesh or "", output=output,
                              scene=item_scene if item_error is None else None, source=row.source,
                              error=item_error))
    return items


def group_jobs(items):
    """Items that can be rendered, grouped by mesh file (first appearance order): a worker reads,
    hashes and loads each mesh once for all its images (several modes, several manifest rows)."""
    groups = {}
    for item in items:
        if item.error is None:
            groups.setdefault(item.mesh, []).append(item)
    return [tuple(group) for group in groups.values()]


def _one_line(exc):
    from ..errors import PolyshadeError

    text = " ".join(str(exc).split())
    return text if isinstance(exc, PolyshadeError) else f"{type(exc).__name__}: {text}"
