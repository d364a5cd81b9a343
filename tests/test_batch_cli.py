"""`polyshade batch` on the command line: a run with bad rows, --force, the bad-input table (one line,
the documented exit code, no traceback, nothing written), and a batch killed with SIGKILL mid-way and
run again (every output complete, nothing finished redone, no partial file, no worker left behind).
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import pytest
from click.testing import CliRunner

from polyshade import primitives
from polyshade.batch import SIDECAR_SUFFIX, SUMMARY_NAME
from polyshade.cli import main
from polyshade.cli.batch import Progress

SMALL = ["--size", "64x48"]


def write_obj(path, vertices, triangles):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices]
    path.write_text("\n".join(lines + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]) + "\n")
    return path


def cli(*args, expect):
    result = CliRunner().invoke(main, ["batch", *[str(a) for a in args]])
    assert result.exit_code == expect, (result.exit_code, result.stdout, result.stderr, result.exception)
    assert "Traceback" not in result.stderr
    return result


def summary(out):
    return json.loads((Path(out) / SUMMARY_NAME).read_text())


@pytest.fixture
def meshes(tmp_path):
    root = tmp_path / "in"
    write_obj(root / "a.obj", *primitives.icosphere(1))
    write_obj(root / "sub" / "b.obj", *primitives.cube())
    return root


def test_manifest_with_bad_rows_exits_1_and_reports_each_failure(meshes, tmp_path):
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 nan 0\nv 1 0 0\nf 1 2 3\n")
    manifest = tmp_path / "list.csv"
    manifest.write_text("mesh,output,ks\nin/a.obj,a.png,0\nnan.obj,nan.png,\nin/sub/b.obj,../b.png,\nin/a.obj,c.png,-2\n")
    out = tmp_path / "out"
    result = cli(manifest, "--out", out, *SMALL, "--workers", "1", expect=1)
    lines = result.stderr.strip().splitlines()
    failures = [line for line in lines if line.startswith("failed: ")]
    assert len(failures) == 3 and any("NaN" in line for line in failures)
    assert any("list.csv line 4" in line and "'..'" in line for line in failures)
    assert any("list.csv line 5" in line and "material.ks must be >= 0" in line for line in failures)
    assert lines[-1].startswith("polyshade batch: 4 items: 1 rendered, 0 skipped (up to date), 3 failed in ")
    assert summary(out)["counts"]["failed"] == 3 and (out / "a.png").is_file()
    assert not (tmp_path / "b.png").exists()


def test_force_and_modes(meshes, tmp_path):
    out = tmp_path / "out"
    first = cli(meshes, "--out", out, *SMALL, "--modes", "flat,phong", "--workers", "2", expect=0)
    assert "4 items: 4 rendered" in first.stderr
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*.png"))
    assert names == ["a.flat.png", "a.phong.png", "sub/b.flat.png", "sub/b.phong.png"]
    stamp = {p: p.stat().st_mtime_ns for p in out.rglob("*.png")}
    assert "0 rendered, 4 skipped" in cli(meshes, "--out", out, *SMALL, "--modes", "flat,phong", expect=0).stderr
    assert "4 rendered, 0 skipped" in cli(meshes, "--out", out, *SMALL, "--modes", "flat,phong", "--force",
                                          "--workers", "1", expect=0).stderr
    assert all(p.stat().st_mtime_ns != t for p, t in stamp.items())
    assert summary(out)["force"] is True


@pytest.mark.parametrize("case, expect, words", [
    ("missing input", 1, "no such file or folder"),
    ("empty folder", 1, "no .obj or .ply files"),
    ("unknown input type", 1, "INPUT must be a folder"),
    ("manifest without mesh column", 1, "no 'mesh' column"),
    ("manifest not utf-8", 1, "not UTF-8"),
    ("json lines of garbage", 1, "no row could be read"),
    ("workers 0", 2, "'--workers': 0 is not in the range"),
    ("workers not a number", 2, "'--workers': 'two' is not a valid integer"),
    ("workers with scheduler", 2, "--workers is for local runs"),
    ("scheduler without port", 2, "--scheduler must look like tcp://HOST:PORT"),
    ("unreachable scheduler", 1, "cannot reach the Dask scheduler at tcp://127.0.0.1:9"),
    ("bad modes", 2, "--modes must be a comma-separated list"),
    ("bad size", 2, "--size must look like WIDTHxHEIGHT"),
    ("missing scene file", 1, "not found"),
    ("out is a file", 1, "exists and is not a folder"),
    ("no --out", 2, "Missing option '--out'"),
])
def test_bad_input_is_one_line_with_its_exit_code(meshes, tmp_path, case, expect, words):
    out = tmp_path / "out"
    (tmp_path / "empty").mkdir()
    (tmp_path / "nomesh.csv").write_text("path\na.obj\n")
    (tmp_path / "latin1.csv").write_bytes("mesh\nd\xe9j\xe0.obj\n".encode("latin-1"))
    (tmp_path / "garbage.jsonl").write_text("hello\nworld\n")
    (tmp_path / "file").write_text("x")
    (tmp_path / "list.txt").write_text("a.obj\n")
    args = {
        "missing input": [tmp_path / "nope", "--out", out],
        "empty folder": [tmp_path / "empty", "--out", out],
        "unknown input type": [tmp_path / "list.txt", "--out", out],
        "manifest without mesh column": [tmp_path / "nomesh.csv", "--out", out],
        "manifest not utf-8": [tmp_path / "latin1.csv", "--out", out],
        "json lines of garbage": [tmp_path / "garbage.jsonl", "--out", out],
        "workers 0": [meshes, "--out", out, "--workers", "0"],
        "workers not a number": [meshes, "--out", out, "--workers", "two"],
        "workers with scheduler": [meshes, "--out", out, "--workers", "2", "--scheduler", "tcp://127.0.0.1:9"],
        "scheduler without port": [meshes, "--out", out, "--scheduler", "tcp://somewhere"],
        "unreachable scheduler": [meshes, "--out", out, "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "0.5"],
        "bad modes": [meshes, "--out", out, "--modes", "flat,sparkly"],
        "bad size": [meshes, "--out", out, "--size", "64by48"],
        "missing scene file": [meshes, "--out", out, "--scene", tmp_path / "nope.json"],
        "out is a file": [meshes, "--out", tmp_path / "file"],
        "no --out": [meshes],
    }[case]
    if case == "unreachable scheduler":
        pytest.importorskip("distributed", reason="dask.distributed is not installed (pip install 'polyshade[distributed]')")
    result = cli(*args, expect=expect)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("polyshade: error: ") and words in lines[0], lines
    assert result.stdout == ""
    assert not out.exists()  # nothing was written


def test_progress_line_counts_and_rate():
    class Stream:
        def __init__(self):
            self.text = ""

        def isatty(self):
            return True

        def write(self, text):
            self.text += text

        def flush(self):
            pass

    stream = Stream()
    bar = Progress(4, stream=stream, width=8)
    for status in ("done", "skipped", "done"):
        bar.update({"status": status, "name": "x", "error": None})
        bar._last_draw = 0  # no throttling in the test
    line = bar.line(now=bar.started + 2.0)
    assert line.startswith("[######--] 3/4  done 2  failed 0  skipped 1  1.5 items/s  ETA 1 s"), line
    bar.close()
    assert "\r\033[K[" in stream.text and stream.text.endswith("\n")


# --------------------------------------------------------------------------------------------------
# kill -9 and resume


def _children(pid):
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry))
    return found


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc to find the worker processes")
def test_killed_batch_resumes_where_it_stopped(tmp_path):
    root = tmp_path / "in"
    for i in range(40):  # distinct files: an icosphere of radius 1 + i/100
        write_obj(root / f"m{i:02d}.obj", *primitives.icosphere(3, radius=1.0 + i / 100))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "polyshade", "batch", str(root), "--out", str(out), "--size", "320x240",
               "--modes", "flat,phong", "--workers", "2"]
    driver = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and driver.poll() is None:
            if len(list(out.glob("*" + SIDECAR_SUFFIX))) >= 4:
                break
            time.sleep(0.005)
        assert driver.poll() is None, "the batch ended before it could be killed: " + driver.stderr.read().decode()
        workers = _children(driver.pid)
        os.kill(driver.pid, signal.SIGKILL)  # the driver only: its workers must follow (PR_SET_PDEATHSIG)
        driver.wait()
        deadline = time.monotonic() + 10
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert workers and not any(_alive(w) for w in workers), "worker processes outlived the killed driver"
    finally:
        try:
            os.killpg(driver.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        driver.stderr.close()

    finished = {p.name[: -len(SIDECAR_SUFFIX)]: (p.parent / p.name[: -len(SIDECAR_SUFFIX)]).stat().st_mtime_ns
                for p in out.glob("*" + SIDECAR_SUFFIX)}
    assert 4 <= len(finished) < 80
    assert not (out / SUMMARY_NAME).exists()

    rerun = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert "Traceback" not in rerun.stderr
    records = {r["name"]: r["status"] for r in summary(out)["items"]}
    assert len(records) == 80
    assert {name for name, status in records.items() if status == "skipped"} == set(finished)
    assert all(status == "done" for name, status in records.items() if name not in finished)
    for name, mtime in finished.items():
        assert (out / name).stat().st_mtime_ns == mtime, f"{name} was finished before the kill and redone"
    for path in out.glob("*.png"):
        assert iio.imread(path).shape == (240, 320, 3)
        assert (out / (path.name + SIDECAR_SUFFIX)).is_file()
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == [".polyshade-batch.lock"]


def test_scheduler_runs_the_batch_on_a_dask_cluster(meshes, tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed "
                                                            "(pip install 'polyshade[distributed]')")
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://")
        result = cli(meshes, "--out", out, *SMALL, "--modes", "none,gouraud", "--scheduler", cluster.scheduler_address,
                     expect=0)
        assert "4 items: 4 rendered, 0 skipped (up to date), 0 failed" in result.stderr
        assert summary(out)["executor"] == f"dask: {cluster.scheduler_address}"
        again = cli(meshes, "--out", out, *SMALL, "--modes", "none,gouraud", "--scheduler", cluster.scheduler_address,
                    expect=0)
        assert "0 rendered, 4 skipped" in again.stderr
