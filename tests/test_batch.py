"""polyshade.batch as a library: discovery and names, the per-item function, content hashes and
resumability, --force, bad manifest rows, and the same batch on the three executors (in-process, a
local process pool of 2 workers, a dask.distributed LocalCluster started here).

Images are small (64x48) and meshes few so that the file stays within ~30 s on a busy 2-core machine.
The command line (exit codes, progress, kill -9 and resume) is tests/test_batch_cli.py.
"""
import json
import os
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import polyshade
from polyshade import primitives
from polyshade.batch import (SIDECAR_SUFFIX, SUMMARY_NAME, BatchError, DaskExecutor, InlineExecutor,
                             LocalExecutor, find_meshes, plan_items, run_batch)
from polyshade.batch.work import is_current, read_sidecar
from polyshade.errors import OutputError

SHARED_MESHES = Path(__file__).resolve().parents[1].parent / "shared" / "meshes"
SMALL = polyshade.load_scene({"width": 64, "height": 48})


def write_obj(path, vertices, triangles):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def generated(tmp_path):
    """A folder of generated meshes: sphere.obj, shapes/torus.obj, shapes/cube.obj, shapes/cube.ply
    (same stem as cube.obj, PLY), a hidden folder and a text file that must be ignored."""
    root = tmp_path / "in"
    write_obj(root / "sphere.obj", *primitives.icosphere(2))
    write_obj(root / "shapes" / "torus.obj", *primitives.torus(1.0, 0.3, 24, 12))
    write_obj(root / "shapes" / "cube.obj", *primitives.cube())
    import trimesh

    v, t = primitives.cube(1.5)
    trimesh.Trimesh(v, t, process=False).export(root / "shapes" / "cube.ply")
    write_obj(root / ".hidden" / "skip.obj", *primitives.cube())
    (root / "notes.txt").write_text("not a mesh\n")
    return root


def run(items, out, executor=None, **kwargs):
    return run_batch(items, out, executor or InlineExecutor(), **kwargs)


def statuses(result):
    return {r["name"]: r["status"] for r in result.records}


def check_outputs(out, result, shape=(48, 64, 3)):
    """Every done/skipped item: a complete image of `shape` and a sidecar vouching for it."""
    for record in result.records:
        if record["status"] in ("done", "skipped"):
            path = Path(out) / record["name"]
            assert iio.imread(path).shape == shape, record
            assert read_sidecar(str(path))["hash"] == record["hash"]
            assert is_current(str(path), record["hash"])
    assert not list(Path(out).rglob(".polyshade-*.tmp"))


# --------------------------------------------------------------------------------------------------
# Discovery and names


def test_folder_is_searched_recursively_in_sorted_order_and_names_are_unique(generated, tmp_path):
    assert find_meshes(generated) == ["shapes/cube.obj", "shapes/cube.ply", "shapes/torus.obj", "sphere.obj"]
    items = plan_items(generated, tmp_path / "out", SMALL)
    assert [i.name for i in items] == ["shapes/cube.obj.png", "shapes/cube.ply.png", "shapes/torus.png", "sphere.png"]
    assert all(i.error is None and i.output.startswith(str(tmp_path / "out")) for i in items)
    assert items[0].scene["width"] == 64 and "mesh" not in items[0].scene
    modes = plan_items(generated, tmp_path / "out", SMALL, modes=["flat", "phong"])
    assert [i.name for i in modes][:2] == ["shapes/cube.obj.flat.png", "shapes/cube.obj.phong.png"]
    assert [i.mode for i in modes][:2] == ["flat", "phong"]


def test_manifest_names_stay_inside_out_and_bad_rows_become_failed_items(generated, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "link").symlink_to(tmp_path)  # a subfolder of --out that leads outside it
    nan_mesh = tmp_path / "nan.obj"
    nan_mesh.write_text("v 0 0 0\nv nan 1 0\nv 1 0 0\nf 1 2 3\n")
    manifest = tmp_path / "list.jsonl"
    rows = [
        {"mesh": "in/sphere.obj", "output": "good/sphere", "mode": "flat"},          # 1 ok, .png added
        {"mesh": "in/sphere.obj", "output": "../escape.png"},                          # 2 unsafe
        {"mesh": "in/sphere.obj", "output": "/abs.png"},                               # 3 unsafe
        {"mesh": "in/sphere.obj", "output": "link/out.png"},                           # 4 through a symlink
        {"mesh": "in/sphere.obj", "output": "good/sphere.png"},                        # 5 duplicate of 1
        {"mesh": "in/sphere.obj", "output": "x.gif"},                                  # 6 unknown format
        {"mesh": "in/sphere.obj", "scene": {"material": {"shininess": -1}}},           # 7 bad override
        {"mesh": "in/sphere.obj", "mdoe": "flat"},                                     # 8 unknown key
        {"mesh": "missing.obj"},                                                       # 9 no such file (worker)
        {"mesh": str(nan_mesh)},                                                       # 10 NaN (worker)
        {"mesh": "in/shapes/torus.obj", "ks": 0, "eye": [0, -3, 3]},                   # 11 ok
    ]
    text = "\n".join(json.dumps(r) for r in rows) + "\n\nnot json\n[1, 2]\n"        # 13, 14 bad lines
    manifest.write_text(text)
    items = plan_items(manifest, out, SMALL)
    assert len(items) == 13
    planned = [i.error for i in items]
    assert planned[0] is None and planned[10] is None and planned[8] is None and planned[9] is None
    for index, words in [(1, "'..'"), (2, "absolute"), (3, "outside --out"), (4, "already used by list.jsonl line 1"),
                         (5, "unknown image format"), (6, "material.shininess must be >= 0"),
                         (7, "unknown key 'mdoe'"), (11, "not valid JSON"), (12, "must be a JSON object")]:
        assert words in planned[index] and "\n" not in planned[index], (index, planned[index])
        assert planned[index].startswith("list.jsonl line"), planned[index]
    assert items[0].name == "good/sphere.png" and items[0].mode == "flat"

    result = run(items, out)
    status = [r["status"] for r in result.records]
    assert status.count("done") == 2 and status.count("failed") == 11 and result.exit_code == 1
    assert "no such file" in result.records[8]["error"]
    assert "NaN" in result.records[9]["error"]
    assert not (tmp_path / "escape.png").exists() and not (tmp_path / "out.png").exists()
    summary = json.loads((out / SUMMARY_NAME).read_text())
    assert summary["counts"] == {"done": 2, "skipped": 0, "failed": 11, "not_run": 0, "total": 13}
    assert len(summary["failed"]) == 11 and all("\n" not in f["error"] for f in summary["failed"])


def test_csv_manifest_with_scene_columns(generated, tmp_path):
    manifest = tmp_path / "list.csv"
    manifest.write_text('mesh,output,mode,width,scene\n'
                        'in/sphere.obj,a.png,flat,32,\n'
                        'in/sphere.obj,b.png,,,"{""material"": {""color"": [0, 1, 0]}}"\n'
                        'in/sphere.obj,c.png,sparkly,,\n'
                        'in/sphere.obj,d.png,,,{not json}\n')
    items = plan_items(manifest, tmp_path / "out", SMALL)
    assert items[0].scene["mode"] == "flat" and items[0].scene["width"] == 32
    assert items[1].scene["material"]["color"] == [0, 1, 0] and items[1].scene["mode"] == "phong"
    assert "mode must be one of" in items[2].error and "line 4" in items[2].error
    assert "not valid JSON" in items[3].error
    result = run(items, tmp_path / "out")
    assert [r["status"] for r in result.records] == ["done", "done", "failed", "failed"]
    assert iio.imread(tmp_path / "out" / "a.png").shape == (48, 32, 3)


@pytest.mark.parametrize("text, words", [
    ("path,output\na.obj,a.png\n", "no 'mesh' column"),
    ("mesh,colour\na.obj,red\n", "unknown column 'colour'"),
    ("", "empty"),
    ("mesh\n", "no rows"),
])
def test_malformed_csv_manifest_is_one_error(tmp_path, text, words):
    manifest = tmp_path / "list.csv"
    manifest.write_text(text)
    with pytest.raises(BatchError, match=words):
        plan_items(manifest, tmp_path / "out")


def test_json_lines_manifest_with_no_readable_row_is_one_error(tmp_path):
    manifest = tmp_path / "list.jsonl"
    manifest.write_text("mesh,output\nsphere.obj,a.png\n")  # a CSV named .jsonl
    with pytest.raises(BatchError, match="no row could be read; the first: list.jsonl line 1: not valid JSON"):
        plan_items(manifest, tmp_path / "out")


# --------------------------------------------------------------------------------------------------
# Resumability


def test_resume_skips_what_is_current_and_redoes_what_changed(generated, tmp_path):
    out = tmp_path / "out"
    first = run(plan_items(generated, out, SMALL), out)
    assert set(statuses(first).values()) == {"done"} and first.exit_code == 0
    check_outputs(out, first)
    mtimes = {p: p.stat().st_mtime_ns for p in out.rglob("*.png")}

    again = run(plan_items(generated, out, SMALL), out)
    assert set(statuses(again).values()) == {"skipped"}
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.png")} == mtimes

    # Same bytes, new mtime: still current (content hashes, not timestamps).
    os.utime(generated / "sphere.obj", ns=(1, 1))
    # Changed bytes, changed scene, a truncated image, an image without its sidecar: rendered again.
    with open(generated / "shapes" / "torus.obj", "a") as f:
        f.write("# a comment changes the bytes\n")
    (out / "shapes" / "cube.obj.png").write_bytes(b"\x89PNG truncated")
    os.unlink(out / ("shapes/cube.ply.png" + SIDECAR_SUFFIX))
    (out / "shapes" / ".polyshade-stale.tmp").write_bytes(b"half an image")
    third = run(plan_items(generated, out, SMALL), out)
    assert statuses(third) == {"shapes/cube.obj.png": "done", "shapes/cube.ply.png": "done",
                               "shapes/torus.png": "done", "sphere.png": "skipped"}
    check_outputs(out, third)
    assert json.loads((out / SUMMARY_NAME).read_text())["stale_temporary_files_removed"] == 1

    ks = run(plan_items(generated, out, SMALL.with_overrides(ks=0.0)), out)
    assert set(statuses(ks).values()) == {"done"}
    forced = run(plan_items(generated, out, SMALL.with_overrides(ks=0.0)), out, force=True)
    assert set(statuses(forced).values()) == {"done"}
    check_outputs(out, forced)


def test_images_are_the_renderers_own(generated, tmp_path):
    out = tmp_path / "out"
    items = plan_items(generated, out, SMALL, modes=["gouraud"])
    run(items, out)
    for item in items:
        expected = polyshade.render(polyshade.load_mesh(item.mesh), SMALL.with_overrides(mode="gouraud"))
        np.testing.assert_array_equal(iio.imread(item.output), expected)


def test_a_second_batch_into_the_same_folder_refuses_to_start(generated, tmp_path):
    out = tmp_path / "out"
    items = plan_items(generated, out, SMALL)
    from polyshade.batch.run import _OutputLock

    out.mkdir()
    with _OutputLock(str(out)):
        with pytest.raises(OutputError, match="another polyshade batch"):
            run(items, out)


# --------------------------------------------------------------------------------------------------
# The executors: the same per-item function, the same files


def test_shared_meshes_on_two_local_worker_processes(tmp_path):
    if not SHARED_MESHES.is_dir():
        pytest.skip(f"the shared sample meshes are not here ({SHARED_MESHES})")
    out = tmp_path / "out"
    items = plan_items(SHARED_MESHES, out, SMALL)
    names = [i.name for i in items]
    assert len(items) >= 10 and "cow.obj.png" in names and "cow.ply.png" in names
    # Every file is planned; the ones under 1.2 MB are rendered (the big scans take seconds to parse on
    # a busy machine; tests/test_pipeline.py renders all of them).
    items = [i for i in items if os.path.getsize(i.mesh) < 1_200_000]
    assert len(items) >= 8
    result = run(items, out, LocalExecutor(workers=2))
    assert result.counts["done"] == len(items), [r for r in result.records if r["status"] != "done"]
    check_outputs(out, result)
    assert len({r["worker"] for r in result.records}) == 2  # both processes took work
    again = run(items, out, InlineExecutor())
    assert again.counts["skipped"] == len(items)


def test_generated_meshes_on_a_dask_local_cluster(generated, tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed "
                                                            "(pip install 'polyshade[distributed]')")
    out, inline_out = tmp_path / "out", tmp_path / "inline"
    bad = write_obj(generated / "zz_bad.obj", [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 5]])  # index out of range
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        items = plan_items(generated, out, SMALL, modes=["flat", "phong"])
        result = run(items, out, DaskExecutor(client=client))
        assert result.counts == {"done": 8, "skipped": 0, "failed": 2, "not_run": 0, "total": 10}
        assert all(str(bad) in r["error"] for r in result.records if r["status"] == "failed")
        check_outputs(out, result)
        again = run(plan_items(generated, out, SMALL, modes=["flat", "phong"]), out, DaskExecutor(client=client))
        assert again.counts["skipped"] == 8
    # The same function in this process writes the same bytes.
    run(plan_items(generated, inline_out, SMALL, modes=["flat", "phong"]), inline_out)
    for path in out.rglob("*.png"):
        assert path.read_bytes() == (inline_out / path.relative_to(out)).read_bytes()
