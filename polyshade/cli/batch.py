"""`polyshade batch`: a folder or manifest of meshes to images, resumable, locally or on Dask."""
import os
import sys
import time

import click

from ._common import MODES, fail_cleanly, report, resume_garbage_collection


class Progress:
    """The progress bar on stderr: items finished of total, done / failed / skipped, rate, ETA.

    On a terminal it is redrawn in place (at most 10 times a second); otherwise (a log file, CI) it is a
    plain line at most every 10 seconds. Failures are printed above it as they arrive, one line each.
    """

    def __init__(self, total, stream=None, enabled=None, width=24):
        self.total = total
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.enabled = True if enabled is None else bool(enabled)
        self.width = width
        self.counts = {"done": 0, "failed": 0, "skipped": 0}
        self.started = time.perf_counter()
        self._last_draw = 0.0
        self._shown = False

    @property
    def finished(self):
        return sum(self.counts.values())

    def line(self, now=None):
        now = time.perf_counter() if now is None else now
        elapsed = max(now - self.started, 1e-9)
        finished = self.finished
        rate = finished / elapsed
        filled = int(self.width * finished / self.total) if self.total else self.width
        bar = "#" * filled + "-" * (self.width - filled)
        eta = f"{(self.total - finished) / rate:.0f} s" if rate > 0 and finished < self.total else "-"
        c = self.counts
        return (f"[{bar}] {finished}/{self.total}  done {c['done']}  failed {c['failed']}  "
                f"skipped {c['skipped']}  {rate:.1f} items/s  ETA {eta}")

    def update(self, record):
        if record["status"] in self.counts:
            self.counts[record["status"]] += 1
        if record["status"] == "failed":
            self._clear()
            report(f"failed: {record['name']}: {record['error']}")
        self._draw()

    def _clear(self):
        if self.tty and self._shown:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self._shown = False

    def _draw(self, force=False):
        if not self.enabled:
            return
        now = time.perf_counter()
        interval = 0.1 if self.tty else 10.0
        if not force and now - self._last_draw < interval and self._shown:
            return
        if not force and not self.tty and now - self.started < interval:
            return  # a short batch in a log: the count line at the end says it all
        self._last_draw = now
        if self.tty:
            self.stream.write("\r\033[K" + self.line(now))
            self._shown = True
        else:
            self.stream.write("progress: " + self.line(now) + "\n")
        self.stream.flush()

    def close(self):
        if self.enabled and self.tty:
            self._draw(force=True)
            self.stream.write("\n")
            self.stream.flush()


def _parse_modes(text):
    from ..errors import SceneError

    if text is None:
        return None
    modes = [m.strip() for m in text.split(",") if m.strip()]
    if modes == ["all"]:
        return list(MODES)
    bad = [m for m in modes if m not in MODES]
    if not modes or bad:
        raise SceneError(f"--modes must be a comma-separated list of {', '.join(MODES)} (or all), got {text!r}")
    return list(dict.fromkeys(modes))


@click.command()
@click.argument("input_path", metavar="INPUT")
@click.option("--out", "out_dir", required=True, metavar="DIR",
              help="Output folder (created if missing). Images keep INPUT's folder structure; each has a "
                   "NAME.polyshade.json beside it, and DIR/polyshade-batch.json is the summary.")
@click.option("--scene", "scene_file", metavar="FILE",
              help="Scene file (JSON or TOML, SPEC.md) every item starts from; its 'mesh' is ignored. "
                   "A manifest's per-item overrides apply on top.")
@click.option("--modes", metavar="M1,M2,..",
              help="Render each mesh in each of these modes (none, flat, gouraud, phong, or all), "
                   "named NAME.MODE.png. Default: the scene's mode, named NAME.png.")
@click.option("--size", metavar="WxH", help="Image size, overriding the scene file's. [default: 800x600]")
@click.option("--workers", type=click.IntRange(min=1), metavar="N",
              help="Local worker processes. [default: the number of cores]")
@click.option("--scheduler", metavar="ADDRESS",
              help="Run on a dask.distributed cluster, e.g. tcp://10.0.0.5:8786, instead of local processes "
                   "(needs the 'distributed' extra; workers must see INPUT and DIR at the same paths).")
@click.option("--scheduler-timeout", type=click.FloatRange(min=0, min_open=True), default=10.0, show_default=True,
              metavar="SECONDS", help="How long to try to reach the --scheduler before giving up.")
@click.option("--force", is_flag=True, help="Render every item again, even those whose output is up to date.")
@click.option("--progress/--no-progress", default=True,
              help="Show the progress bar on stderr (redrawn on a terminal, a line every 10 s otherwise).")
@fail_cleanly
def batch(input_path, out_dir, scene_file, modes, size, workers, scheduler, scheduler_timeout, force, progress):
    """Render every mesh of INPUT into DIR; resumable, locally or on a Dask cluster.

    \b
    INPUT is one of
      a folder     searched recursively for .obj and .ply files (sorted order);
                   images are named by their path under it: sub/a.obj -> DIR/sub/a.png
      a manifest   CSV with a header row, or JSON lines (.jsonl): per row 'mesh' (relative to the
                   manifest's folder), optional 'output' (a name under DIR) and optional scene
                   overrides: a 'scene' JSON object and/or columns named like scene keys
                   (mode, width, height, ks, eye, ...)
    \b
    An item whose image exists and whose mesh bytes, effective scene and polyshade version are
    unchanged (the hash in NAME.polyshade.json) is skipped; a killed batch continues where it stopped.
    A failing item is recorded in the summary and does not stop the batch.
    \b
    Exit codes: 0 every item rendered or up to date; 1 an item failed, or INPUT, DIR or the cluster
    cannot be used; 2 a bad option.
    \b
    Examples:
      polyshade batch meshes/ --out thumbs --size 256x192 --modes flat,phong
      polyshade batch list.csv --out renders --scene studio.json --workers 4
      polyshade batch meshes/ --out thumbs --scheduler tcp://scheduler:8786
    """
    from ..batch import (DaskExecutor, LocalExecutor, check_scheduler_address, count_line, plan_items,
                         run_batch)
    from ..errors import SceneError
    from ..scene import load_scene, parse_size

    if scheduler is not None and workers is not None:
        raise SceneError("--workers is for local runs; with --scheduler the Dask cluster's workers are used")
    if scheduler is not None:
        check_scheduler_address(scheduler)
    mode_list = _parse_modes(modes)
    scene = load_scene(scene_file)
    if size:
        width, height = parse_size(size, key="--size")
        scene = scene.with_overrides(width=width, height=height)
    out_dir = os.path.abspath(out_dir)
    items = plan_items(input_path, out_dir, base_scene=scene, modes=mode_list)
    if scheduler is not None:
        executor = DaskExecutor(scheduler, timeout=scheduler_timeout)
        executor.connect()  # an unreachable cluster fails here, before the output folder is touched
    else:
        executor = LocalExecutor(workers)
    bar = Progress(len(items), enabled=None if progress else False)
    resume_garbage_collection()
    extra = {"input": os.path.abspath(input_path), "scene_file": scene_file and os.path.abspath(scene_file),
             "modes": mode_list, "force": force}
    try:
        result = run_batch(items, out_dir, executor, force=force, on_record=bar.update, summary_extra=extra)
    finally:
        bar.close()
        if scheduler is not None:
            executor.close()
    report(f"polyshade batch: {count_line(result)}")
    if result.interrupted:
        report("polyshade: interrupted; run the same command again to continue")
        sys.exit(130)
    sys.exit(result.exit_code)
