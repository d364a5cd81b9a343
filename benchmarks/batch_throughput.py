"""Batch throughput: meshes per second of `polyshade batch` against the number of local workers.

    python -m benchmarks.batch_throughput [--workers 1,2] [--meshes 32] [--size 256x192] [--repeat 3]

Each run is the real command, `polyshade batch DIR --out OUT --force --workers N`, in a fresh process,
over generated meshes (icospheres of level 4, 5,120 triangles, each a different radius so that every
file is distinct) in Phong. Two figures per run:

- end to end: items / wall time of the whole command (interpreter start, worker processes started,
  the JIT cache loaded once per worker, every mesh read, hashed, loaded, rendered, written with its
  sidecar, the summary written): what a user waits for;
- steady state: items / (sum of per-item seconds / N), from the summary's records, i.e. without the
  start-up, what a long batch approaches.

Runs of different worker counts are interleaved (1 2 1 2 ...) so that a slow spell of this shared
machine hits all of them alike; each figure is the median over --repeat runs. Writes
benchmarks/results/batch_throughput.md.
"""
import argparse
import json
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .common import child_env, provenance

REPO_ROOT = Path(__file__).resolve().parents[1]
RESULT = REPO_ROOT / "benchmarks" / "results" / "batch_throughput.md"


def make_meshes(folder, count):
    from polyshade import primitives

    folder.mkdir(parents=True, exist_ok=True)
    for i in range(count):
        vertices, triangles = primitives.icosphere(4, radius=1.0 + i / 1000)
        lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]
        (folder / f"sphere{i:03d}.obj").write_text("\n".join(lines) + "\n")
    return len(triangles)


def one_run(meshes, out, workers, size):
    command = [sys.executable, "-m", "polyshade", "batch", str(meshes), "--out", str(out), "--force",
               "--size", size, "--workers", str(workers), "--no-progress"]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=child_env())
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"batch failed ({done.returncode}): {done.stderr.strip()}")
    summary = json.loads((out / "polyshade-batch.json").read_text())
    records = summary["items"]
    assert all(r["status"] == "done" for r in records)
    busy = sum(r["seconds"] - r.get("warmup_seconds", 0.0) for r in records)
    return {"items": len(records), "wall": wall, "end_to_end": len(records) / wall,
            "steady": len(records) / (busy / workers)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts [1,2]")
    parser.add_argument("--meshes", type=int, default=32, help="how many meshes [32]")
    parser.add_argument("--size", default="256x192", help="image size [256x192]")
    parser.add_argument("--repeat", type=int, default=3, help="runs per worker count [3]")
    parser.add_argument("--out", default=str(RESULT), help=f"Markdown result [{RESULT.relative_to(REPO_ROOT)}]")
    args = parser.parse_args(argv)
    counts = [int(w) for w in args.workers.split(",")]
    command = "python -m benchmarks.batch_throughput " + shlex.join(argv if argv is not None else sys.argv[1:])
    info = provenance(command.strip())

    runs = {w: [] for w in counts}
    with tempfile.TemporaryDirectory(prefix="polyshade-batch-bench-") as tmp:
        tmp = Path(tmp)
        triangles = make_meshes(tmp / "in", args.meshes)
        one_run(tmp / "in", tmp / "warm", 1, "16x12")  # JIT cache filled, files in the page cache
        for _ in range(args.repeat):
            for w in counts:
                runs[w].append(one_run(tmp / "in", tmp / f"out{w}", w, args.size))
                print(f"workers {w}: {runs[w][-1]['end_to_end']:.2f} items/s end to end, "
                      f"{runs[w][-1]['steady']:.2f} steady", file=sys.stderr)

    base = statistics.median(r["end_to_end"] for r in runs[counts[0]])
    base_steady = statistics.median(r["steady"] for r in runs[counts[0]])
    rows = []
    for w in counts:
        e2e = statistics.median(r["end_to_end"] for r in runs[w])
        steady = statistics.median(r["steady"] for r in runs[w])
        wall = statistics.median(r["wall"] for r in runs[w])
        rows.append(f"| {w} | {e2e:.2f} | {wall:.2f} | {e2e / base:.2f}x | {steady:.2f} | {steady / base_steady:.2f}x |")

    text = [
        "# Batch throughput: meshes per second against local worker count",
        "",
        f"`polyshade batch` over {args.meshes} generated meshes (icosphere level 4, {triangles:,} triangles "
        f"each, distinct files), Phong, {args.size}, `--force`; median of {args.repeat} runs per worker "
        f"count, runs interleaved. Each local worker process gets cores // workers Numba threads.",
        "",
        "| workers | end to end (meshes/s) | wall (s) | speed-up | steady state (meshes/s) | speed-up |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
        "End to end: items / wall time of the whole command (Python start, worker processes spawned, the JIT "
        "cache loaded once per worker, every mesh read + hashed + parsed + rendered + PNG-encoded + written "
        "with its sidecar, the summary). Steady state: items / (sum of per-item seconds / workers), without "
        "the start-up: what a long batch approaches.",
        "",
        "## Provenance",
        "",
        *[f"- {key}: {value}" for key, value in info.items()],
        "",
        "This machine is shared (other sessions' tests and benchmarks run beside it): the load average above "
        "says how busy it was; figures from a quiet machine are higher and scale closer to the core count.",
        "",
    ]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
