"""The benchmark suite's quick mode runs end to end and writes its results with provenance.

This is what CI exercises of benchmarks/ (the full run takes up to 30 minutes and is run by hand).
The peer (llvmpipe through moderngl) and the plots (matplotlib) are optional: without them the run
must still pass and say that it skipped them.
"""
import csv
import io
import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
PROVENANCE_KEYS = ("date", "cpu", "cores", "python", "numpy", "numba", "polyshade", "command")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "benchmarks.run", "--quick", "--out", str(out)],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out, proc.stdout, elapsed


def test_quick_mode_is_quick(quick_run):
    _, stdout, elapsed = quick_run
    # The first warm-up compiles every kernel when the Numba cache is empty (~15 s here); that is not
    # the suite's own time, and the rest must stay well under a minute.
    match = re.search(r"kernels warmed up in ([0-9.]+) s", stdout)
    compile_s = float(match.group(1)) if match else 0.0
    assert elapsed - compile_s < 60.0, f"quick mode took {elapsed:.1f} s ({compile_s:.1f} s of it warming up)"


def test_every_results_file_has_provenance(quick_run):
    out, _, _ = quick_run
    md = sorted(out.glob("*.md"))
    assert {p.name for p in md} >= {"report.md", "time_vs_error.md", "scaling.md", "peers.md"}
    for path in md:
        text = path.read_text()
        for key in PROVENANCE_KEYS:
            assert f"| {key} |" in text, (path.name, key)
        assert "python -m benchmarks.run --quick" in text, path.name
    for path in (out / "data").glob("*.csv"):
        head = path.read_text().splitlines()[:len(PROVENANCE_KEYS) + 3]
        for key in PROVENANCE_KEYS:
            assert any(line.startswith(f"# {key}:") for line in head), (path.name, key)
    data = json.loads((out / "data" / "results.json").read_text())
    assert set(PROVENANCE_KEYS) <= set(data["provenance"])


def _csv(path):
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    return list(csv.DictReader(io.StringIO("\n".join(lines))))


def test_time_against_error_rows(quick_run):
    out, _, _ = quick_run
    rows = _csv(out / "data" / "time_vs_error.csv")
    modes = {r["mode"] for r in rows}
    assert modes == {"none", "flat", "gouraud", "phong"}
    assert {r["surface"] for r in rows} >= {"sphere", "ellipsoid", "torus"}
    for r in rows:
        assert float(r["seconds_median"]) > 0.0
        assert int(r["covered_both"]) > 0
    # The accuracy ordering the renderer issue promises shows in the benchmark's figures too.
    by = {(r["surface"], r["mesh"], r["width"], r["mode"]): float(r["mae"]) for r in rows}
    key = ("sphere", "ico3", "128")
    assert by[key + ("phong",)] < by[key + ("gouraud",)] < by[key + ("flat",)]
    report = (out / "time_vs_error.md").read_text()
    assert "## Conclusions" in report and "30 dB" in report


def test_scaling_has_stages_and_exponents(quick_run):
    out, _, _ = quick_run
    rows = _csv(out / "data" / "scaling.csv")
    assert {r["kind"] for r in rows} >= {"triangles", "resolution", "overdraw", "threads"}
    assert any(k.startswith("stage_raster") for k in rows[0])
    text = (out / "scaling.md").read_text()
    assert "Growth exponents" in text
    assert "images identical" in text and "**NO**" not in text  # 1 and 2 threads give the same image


def test_peers_ran_or_said_why_not(quick_run):
    out, stdout, _ = quick_run
    text = (out / "peers.md").read_text()
    if "peer llvmpipe skipped:" in text:
        assert "peer llvmpipe skipped:" in stdout
        return
    assert "ratio polyshade / llvmpipe" in text
    rows = json.loads((out / "data" / "results.json").read_text())["data"]["peers"]["rows"]
    assert rows
    for r in rows:
        # Same SPEC, same shaders: the two renderers agree within SPEC's 1-unit rounding allowance.
        assert r["only_llvmpipe"] + r["only_polyshade"] <= 0.001 * r["covered_both"] + 2, r
        assert r["mae"] < 0.5 and r["max_abs"] <= 8, r
        assert math.isfinite(r["ratio"]) and r["ratio"] > 0


def test_plots_written_or_skipped(quick_run):
    out, stdout, _ = quick_run
    pngs = list(out.glob("*.png"))
    if "plots skipped" in stdout:
        assert not pngs
        return
    names = {p.name for p in pngs}
    assert any(n.startswith("time_vs_error_") for n in names)
    assert "heatmaps.png" in names and "scaling_triangles.png" in names
    for p in pngs:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert p.stat().st_size < 400_000, p.name


def test_jit_reports_the_median_cold_process_and_the_range(monkeypatch):
    from benchmarks import jit

    walls = iter([9.0, 0.5, 12.0, 11.0, 0.7, 14.0, 10.0, 0.6, 13.0])  # cold, warm, one process, cold, ...
    jobs_asked = []

    def fake_child(cache_dir, threads, compile_jobs=None):
        wall = next(walls)
        jobs_asked.append(compile_jobs)
        modes = {m: {"first_s": 0.01, "second_s": 0.001} for m in ("none", "flat", "gouraud", "phong")}
        return {"import_s": 0.3, "prepare_s": wall - 0.4, "modes": modes, "total_s": wall, "process_wall_s": wall}

    monkeypatch.setattr(jit, "_child", fake_child)
    monkeypatch.setattr(jit, "COLD_RUNS", 3)
    result = jit.run(2)
    assert jobs_asked == [None, None, 1] * 3
    assert result["cold"]["process_wall_s"] == 10.0 and result["warm_cache"]["process_wall_s"] == 0.6
    assert result["serial"]["process_wall_s"] == 13.0
    table = jit.table(result)
    assert "| whole process (wall) | 10.00 | - | 0.60 | - | 13.00 |" in table
    assert "| mesh normals (on an empty cache: compiling every kernel) | 9.60 | - | 0.20 | - | 12.60 |" in table
    assert "| whole process, all 3 runs (wall) | 9.00-11.00 | - | 0.50-0.70 | - | 12.00-14.00 |" in table


def test_child_processes_import_the_polyshade_being_measured(tmp_path, monkeypatch):
    # A child would otherwise import whichever polyshade its interpreter finds first (a stale
    # installed copy was once timed in place of the work tree). Here a decoy comes first.
    decoy = tmp_path / "decoy" / "polyshade"
    decoy.mkdir(parents=True)
    (decoy / "__init__.py").write_text("")
    monkeypatch.setenv("PYTHONPATH", str(decoy.parent))
    sys.path.insert(0, str(REPO_ROOT))
    try:
        from benchmarks.common import child_env
    finally:
        sys.path.remove(str(REPO_ROOT))
    import polyshade

    code = "import polyshade, sys; sys.stdout.write(polyshade.__file__)"
    seen = [subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=60, check=True).stdout for env in (None, child_env())]
    assert Path(seen[0]).resolve() == (decoy / "__init__.py").resolve()  # the decoy is in the way
    assert Path(seen[1]).resolve() == Path(polyshade.__file__).resolve()


def test_thread_loss_writes_its_four_sections(tmp_path):
    # The standalone diagnosis of the 2-against-1 speed-up, on a scene small enough for CI: every
    # section written, the numbers in them numbers, and the two thread counts' images identical.
    out = tmp_path / "thread_loss.md"
    proc = subprocess.run([sys.executable, "-m", "benchmarks.thread_loss", "--level", "4", "--size", "640x480",
                           "--frames", "4", "--pairs", "1", "--start-delay", "1.5", "--out", str(out)],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    text = out.read_text()
    for key in PROVENANCE_KEYS:
        assert f"| {key} |" in text, key
    for heading in ("## 1. Back to back", "## 2. Two one-thread processes at once", "## 3. Stages",
                    "## 4. The draw's parts"):
        assert heading in text, heading
    assert "Images of 1 and 2 threads identical: yes." in text
    pair = re.search(r"^\| 1 \| ([0-9.]+) \| ([0-9.]+) \| ([0-9.]+) \| ([0-9.]+) \| \*\*([0-9.]+)x\*\* \| ([0-9.]+)x \|$",
                     text, re.M)
    assert pair, text
    one_median, one_min, two_median, two_min = (float(pair.group(i)) for i in range(1, 5))
    assert 0 < one_min <= one_median and 0 < two_min <= two_median
    assert float(pair.group(5)) == pytest.approx(one_median / two_median, abs=0.01)
    frame_row = re.search(r"^\| frame \| ([0-9.]+) \| ([0-9.]+) \|", text, re.M)
    assert frame_row and float(frame_row.group(1)) > 0 and float(frame_row.group(2)) > 0
    assert re.search(r"^\| 1 thread \| calling \| [0-9.]+ \| [0-9.]+ \| [0-9.]+ \|$", text, re.M)
