"""Where a two-thread frame loses time against a one-thread frame, for one scene.

    python -m benchmarks.thread_loss [--level 6] [--mode none] [--size 3840x2160] [--frames 60] [--pairs 3]

The thread comparison of scaling.md gives one number per scene, 2 threads against 1, from frames
interleaved in one process. This takes a frame apart to show where the second thread's time goes:

1. Back to back: the frame on one thread in a process of its own, then on two in another, each the
   median of --frames frames (no interleaving: the pool's thread never sleeps through a one-thread
   frame), --pairs times. The speed-up is that of each pair's medians.
2. Two processes at once: two one-thread processes rendering the same frames at the same time
   (started on the same clock tick) against one alone right before them: what the two cores slow
   each other down by when they share nothing but the machine.
3. Stages: one and two threads interleaved in one process, each stage's minimum and median over
   the frames (Frame.stats["seconds"]; the binning of the draw list by band, inside the raster
   stage, timed on its own), and what of the frame no stage holds.
4. The draw's parts: each thread's wall time and CPU time (time.thread_time) in
   polyshade.kernels.bands._draw_part, the loop that draws and resolves the bands; a thread's wall
   time beyond its CPU time is time it slept (for the GIL or the band queue's lock).

Timings on a shared machine drift by minutes: compare the rows of one run, and repeat the run.
Writes benchmarks/results/thread_loss.md.
"""
import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from . import common
from .common import markdown_table, provenance_markdown

RESULT = Path(__file__).resolve().parent / "results" / "thread_loss.md"


def _scene_and_mesh(level, mode, width, height):
    from polyshade.primitives import icosphere

    scene = common.make_scene(mode, width, height)
    return scene, common.prepare_mesh(*icosphere(level), scene)


def child(level, mode, width, height, threads, frames, start_at):
    """Time `frames` frames (common.render_timer's) on `threads` threads, after 3 untimed ones and
    after waiting for the clock to reach start_at; print {"frame": [s, ...], "raster": [s, ...]}
    as JSON."""
    scene, mesh = _scene_and_mesh(level, mode, width, height)
    recorder = common.StatsRecorder(common.render_timer(mesh, scene, threads))
    for _ in range(3):
        recorder()
    recorder.reset()
    while time.time() < start_at:
        time.sleep(0.0005)
    frame_s, _ = common.time_call(recorder, frames, warmup=0)
    print(json.dumps({"frame": frame_s, "raster": [st["seconds"]["raster"] for st in recorder.stats]}))


def _children(args, threads_each):
    """Run one child process per entry of threads_each, all starting their timed frames at the same
    moment (args.start_delay seconds from now: time for them to import and warm up); their results,
    in order."""
    start_at = time.time() + args.start_delay
    command = [sys.executable, "-m", "benchmarks.thread_loss", "--child", "--level", str(args.level),
               "--mode", args.mode, "--size", args.size, "--frames", str(args.frames), "--start-at",
               str(start_at)]
    root = Path(__file__).resolve().parents[1]
    procs = [subprocess.Popen(command + ["--threads", str(n)], cwd=root, env=common.child_env(),
                              stdout=subprocess.PIPE, text=True) for n in threads_each]
    results = []
    try:
        for proc in procs:
            out, _ = proc.communicate(timeout=600)
            if proc.returncode:
                raise SystemExit(f"thread_loss: a child process failed (exit code {proc.returncode})")
            results.append(json.loads(out.strip().splitlines()[-1]))
    finally:
        for proc in procs:  # after a failure, the others are not left running
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return results


def _ms(seconds):
    return common.fmt_ms(seconds, 2)


def back_to_back(args):
    """Section 1: rows, and the speed-ups of the medians and of the minimums."""
    rows, speedups = [], []
    for pair in range(args.pairs):
        (one,) = _children(args, [1])
        (two,) = _children(args, [2])
        m1, m2 = np.median(one["frame"]), np.median(two["frame"])
        speedups.append((m1 / m2, min(one["frame"]) / min(two["frame"])))
        rows.append([str(pair + 1), _ms(m1), _ms(min(one["frame"])), _ms(m2), _ms(min(two["frame"])),
                     f"**{m1 / m2:.2f}x**", f"{speedups[-1][1]:.2f}x"])
        common.log("back to back: " + " | ".join(rows[-1]))
    return rows, speedups


def side_by_side(args):
    """Section 2: a one-thread process alone, then two started together, --pairs times."""
    rows = []
    for pair in range(args.pairs):
        (alone,) = _children(args, [1])
        together = _children(args, [1, 1])
        a = np.median(alone["raster"])
        t = [np.median(r["raster"]) for r in together]
        rows.append([str(pair + 1), _ms(a), " / ".join(_ms(x) for x in t),
                     " / ".join(f"{x / a - 1:+.0%}" for x in t)])
        common.log("side by side: " + " | ".join(rows[-1]))
    return rows


class _Instrumented:
    """bands.bin_triangles and bands._draw_part wrapped to time them (per thread, wall and CPU),
    restored on exit."""

    def __enter__(self):
        import threading

        from polyshade.kernels import bands

        self.bands, self.binning, self.parts = bands, [], []
        self._bin, self._part = bands.bin_triangles, bands._draw_part

        def bin_triangles(*a):
            t0 = time.perf_counter()
            result = self._bin(*a)
            self.binning.append(time.perf_counter() - t0)
            return result

        def draw_part(part, *a):
            c0, w0 = time.thread_time(), time.perf_counter()
            self._part(part, *a)
            self.parts.append((threading.get_ident(), time.perf_counter() - w0, time.thread_time() - c0))

        bands.bin_triangles, bands._draw_part = bin_triangles, draw_part
        return self

    def __exit__(self, *exc):
        self.bands.bin_triangles, self.bands._draw_part = self._bin, self._part


def in_process(args):
    """Sections 3 and 4: stage and draw-part times, one and two threads interleaved
    (common.time_interleaved)."""
    import threading

    scene, mesh = _scene_and_mesh(args.level, args.mode, args.width, args.height)
    main = threading.get_ident()
    stages = {1: [], 2: []}
    parts = {1: [], 2: []}
    with _Instrumented() as probe:
        def timed(threads):
            recorder = common.StatsRecorder(common.render_timer(mesh, scene, threads))

            def frame():
                probe.binning.clear()
                probe.parts.clear()
                result = recorder()
                seconds = dict(recorder.stats.pop()["seconds"])
                wall = sum(seconds.values())  # the stages and "other", the wall time no stage holds
                other = seconds.pop("other")
                seconds["(binning, inside raster)"] = sum(probe.binning)
                seconds["(in no stage)"] = other
                seconds["frame"] = wall
                stages[threads].append(seconds)
                parts[threads].append(sorted(probe.parts, key=lambda p: p[0] != main))
                return result
            return frame

        _, last = common.time_interleaved({1: timed(1), 2: timed(2)}, args.frames, warmup=3)
    for threads in (1, 2):
        del stages[threads][:3], parts[threads][:3]  # the warm-up's
    same = bool(np.array_equal(last[1].image, last[2].image))
    names = [k for k in stages[1][0] if k != "frame"] + ["frame"]
    stage_rows = []
    for name in names:
        one = [s.get(name, 0.0) for s in stages[1]]
        two = [s.get(name, 0.0) for s in stages[2]]
        stage_rows.append([name, _ms(min(one)), _ms(min(two)), _ms(np.median(one)), _ms(np.median(two)),
                           f"{min(one) / min(two):.2f}x" if min(two) > 0 else "-"])
    part_rows = []
    cpu = {}
    for threads, who_list in ((1, ("calling",)), (2, ("calling", "pool"))):
        for index, who in enumerate(who_list):
            frames = [f for f in parts[threads] if len(f) > index]
            if not frames:  # a frame too small to split runs its draw in one part
                part_rows.append([f"{threads} thread{'s' if threads > 1 else ''}", who, "-", "-", "-"])
                continue
            cpu.setdefault(threads, []).append(np.median([f[index][2] for f in frames]))
            # (thread_time and perf_counter tick differently: a few microseconds either way)
            asleep = max(0.0, float(np.median([f[index][1] - f[index][2] for f in frames])))
            part_rows.append([f"{threads} thread{'s' if threads > 1 else ''}", who,
                              _ms(np.median([f[index][1] for f in frames])), _ms(cpu[threads][-1]), _ms(asleep)])
    cpu_ratio = sum(cpu[2]) / sum(cpu[1]) if len(cpu.get(2, ())) == 2 else None
    return stage_rows, part_rows, same, cpu_ratio


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--level", type=int, default=6, help="icosphere subdivision level [default: 6]")
    parser.add_argument("--mode", default="none", choices=common.MODES, help="shading mode [default: none]")
    parser.add_argument("--size", default="3840x2160", help="image size WxH [default: 3840x2160]")
    parser.add_argument("--frames", type=int, default=60, help="timed frames per measurement [default: 60]")
    parser.add_argument("--pairs", type=int, default=3, help="pairs of processes in sections 1 and 2 [default: 3]")
    parser.add_argument("--out", type=Path, default=RESULT)
    parser.add_argument("--start-delay", type=float, default=3.0,
                        help="seconds the child processes get to start before their timed frames [default: 3]")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--threads", type=int, default=1, help=argparse.SUPPRESS)
    parser.add_argument("--start-at", type=float, default=0.0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    args.width, args.height = (int(v) for v in args.size.split("x"))
    if args.child:
        child(args.level, args.mode, args.width, args.height, args.threads, args.frames, args.start_at)
        return
    common.set_command("python -m benchmarks.thread_loss " + " ".join(sys.argv[1:] if argv is None else argv))
    common.warm_up_kernels(2)
    pair_rows, speedups = back_to_back(args)
    together_rows = side_by_side(args)
    stage_rows, part_rows, same, cpu_ratio = in_process(args)
    label = f"icosphere {args.level}, {args.mode}, {args.width}x{args.height}"
    text = [
        f"# Where two threads lose time: {label}", "",
        provenance_markdown({"scene": label, "frames per measurement": args.frames, "pairs": args.pairs}), "",
        __doc__.split("\n\n", 2)[2].strip(), "",
        "## 1. Back to back, each thread count in a process of its own", "",
        markdown_table(["pair", "1 thread median ms", "1 thread min", "2 threads median ms", "2 threads min",
                        "speed-up (medians)", "speed-up (mins)"], pair_rows), "",
        f"Speed-up over the pairs: {min(s for s, _ in speedups):.2f}-{max(s for s, _ in speedups):.2f}x "
        f"(medians), {min(s for _, s in speedups):.2f}-{max(s for _, s in speedups):.2f}x (minimums).", "",
        "## 2. Two one-thread processes at once", "",
        markdown_table(["pair", "raster ms, alone (median)", "raster ms, two at once", "change"], together_rows), "",
        "## 3. Stages, 1 and 2 threads interleaved in one process", "",
        markdown_table(["stage", "1 thread min ms", "2 threads min ms", "1 thread median", "2 threads median",
                        "1 / 2 (mins)"], stage_rows), "",
        f"Images of 1 and 2 threads identical: {'yes' if same else 'NO'}.", "",
        "## 4. The draw's parts (medians)", "",
        markdown_table(["frame", "thread", "wall ms", "CPU ms", "asleep ms"], part_rows), "",
        (f"CPU time of the two threads' parts against the one thread's: {cpu_ratio:.2f}x." if cpu_ratio
         else "The two-thread frame drew in one part: no second thread's CPU time to compare."), "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(text))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
