"""The driver: lock the output folder, clear what a killed run left, run the jobs on an executor,
collect the records, write the summary."""
from __future__ import annotations

import datetime
import errno
import json
import os
import time
from dataclasses import dataclass, field

from ..errors import OutputError
from .plan import LOCK_NAME, SUMMARY_NAME, TEMP_PREFIX, group_jobs
from .work import failed_record, write_atomic

STATUSES = ("done", "skipped", "failed")


@dataclass
class BatchResult:
    """What a batch did: one record per item (in input order) and the counts."""

    records: list
    seconds: float
    summary_path: str | None = None
    interrupted: bool = False
    counts: dict = field(default_factory=dict)

    @property
    def failed(self):
        return self.counts.get("failed", 0)

    @property
    def exit_code(self):
        return 1 if self.failed or self.interrupted else 0


class _OutputLock:
    """An exclusive lock on the output folder for the driver's lifetime (flock: released by the kernel
    when the process dies, even by kill -9), so that a second batch into the same folder refuses to
    start instead of racing this one, and this one may clear stale temporary files."""

    def __init__(self, out_dir):
        self.path = os.path.join(out_dir, LOCK_NAME)
        self.fd = None

    def __enter__(self):
        import fcntl

        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(self.fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise OutputError(f"{os.path.dirname(self.path)}: another polyshade batch is writing "
                                  f"to this folder") from None
            raise
        return self

    def __exit__(self, *exc):
        os.close(self.fd)


def prepare_output_folder(out_dir):
    """Create the output folder (OutputError when that is impossible)."""
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise OutputError(f"--out {out_dir}: exists and is not a folder")
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--out {out_dir}: cannot create the folder ({exc.strerror or exc})") from None
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise OutputError(f"--out {out_dir}: the folder is not writable")


def remove_stale_temporaries(out_dir):
    """Delete the temporary files a killed run left (.polyshade-*.tmp). Safe under the folder lock:
    no other batch writes here. Returns how many were removed."""
    removed = 0
    for root, dirs, files in os.walk(out_dir):
        for name in files:
            if name.startswith(TEMP_PREFIX) and name.endswith(".tmp"):
                try:
                    os.unlink(os.path.join(root, name))
                    removed += 1
                except OSError:
                    pass
    return removed


def run_batch(items, out_dir, executor, force=False, on_record=None, summary_extra=None):
    """Render `items` (plan.plan_items) into `out_dir` on `executor` (executors.*).

    Items with a planning error are recorded as failed without being sent. `on_record(record)` is
    called in the driver for every record as it arrives (the CLI's progress bar). The summary,
    out_dir/polyshade-batch.json, is written at the end (also after Ctrl-C, marked interrupted).
    Returns a BatchResult.
    """
    out_dir = os.path.abspath(os.fspath(out_dir))
    prepare_output_folder(out_dir)
    started_at = datetime.datetime.now(datetime.timezone.utc)
    started = time.perf_counter()
    records = {}

    def accept(record):
        records[record["index"]] = record
        if on_record is not None:
            on_record(record)

    interrupted = False
    with _OutputLock(out_dir):
        stale = remove_stale_temporaries(out_dir)
        for item in items:
            if item.error is not None:
                accept(failed_record(item, item.error))
        try:
            for _, job_records in executor.map_jobs(group_jobs(items), force=force):
                for record in job_records:
                    accept(record)
        except KeyboardInterrupt:
            interrupted = True
        seconds = time.perf_counter() - started
        ordered = [records[item.index] if item.index in records else
                   {**failed_record(item, None), "status": "not run"} for item in items]
        counts = {status: sum(r["status"] == status for r in ordered) for status in STATUSES}
        counts["not_run"] = sum(r["status"] == "not run" for r in ordered)
        counts["total"] = len(ordered)
        result = BatchResult(ordered, seconds, interrupted=interrupted, counts=counts)
        result.summary_path = write_summary(out_dir, result, started_at, executor, stale, summary_extra)
    return result


def write_summary(out_dir, result, started_at, executor, stale, extra=None):
    from .. import __version__

    summary = {
        "polyshade": __version__,
        "started": started_at.strftime("%Y-%m-%d %H:%M:%S UTC"),
        "seconds": round(result.seconds, 3),
        "executor": getattr(executor, "description", type(executor).__name__),
        "interrupted": result.interrupted,
        "counts": result.counts,
        "stale_temporary_files_removed": stale,
    }
    summary.update(extra or {})
    summary["failed"] = [{"name": r["name"], "error": r["error"]} for r in result.records if r["status"] == "failed"]
    summary["items"] = result.records
    path = os.path.join(out_dir, SUMMARY_NAME)
    try:
        write_atomic(path, (json.dumps(summary, indent=1) + "\n").encode("utf-8"))
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the summary ({exc.strerror or exc})") from None
    return path


def count_line(result):
    """The one line that ends a batch: counts, time, rate, where the summary is."""
    c = result.counts
    rate = (c["done"] + c["failed"] + c["skipped"]) / result.seconds if result.seconds > 0 else 0.0
    text = (f"{c['total']} item{'s' if c['total'] != 1 else ''}: {c['done']} rendered, {c['skipped']} skipped "
            f"(up to date), {c['failed']} failed")
    if c.get("not_run"):
        text += f", {c['not_run']} not run (interrupted)"
    text += f" in {result.seconds:.1f} s ({rate:.1f} items/s)"
    if result.summary_path:
        text += f"; summary: {result.summary_path}"
    return text
