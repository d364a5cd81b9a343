"""Batch rendering: many meshes to many images, resumable, locally or on a Dask cluster.

    from polyshade.batch import plan_items, run_batch, LocalExecutor, DaskExecutor
    items = plan_items("meshes/", "thumbs/", base_scene=polyshade.load_scene({"width": 128, "height": 96}))
    result = run_batch(items, "thumbs/", LocalExecutor(workers=2))      # or DaskExecutor("tcp://host:8786")
    result.counts            # {'done': ..., 'skipped': ..., 'failed': ..., 'total': ...}

The pieces, one job each:

    plan.py       INPUT (folder / mesh / CSV or JSON-lines manifest) -> Items with safe, unique output
                  names and the effective scene of each; bad rows become failed items (driver only)
    work.py       run_job / render_item: the per-item function every executor runs (item in, record
                  out, never raises for a bad item), content hashes and sidecars, atomic writes
    executors.py  InlineExecutor, LocalExecutor (process pool), DaskExecutor (dask.distributed)
    run.py        run_batch: the output-folder lock, stale temporaries, collecting records, the summary

Resumability: OUTPUT.polyshade.json beside each image holds the item's content hash (mesh bytes,
effective scene, polyshade version, output format); an item whose image is in place and vouched for
by a matching sidecar is skipped (``force=True`` renders it again). See work.py for the write order
that keeps a killed batch from leaving anything a later run would trust.
"""
from .executors import DaskExecutor, InlineExecutor, LocalExecutor, check_scheduler_address
from .plan import SIDECAR_SUFFIX, SUMMARY_NAME, BatchError, Item, find_meshes, group_jobs, plan_items
from .run import BatchResult, count_line, run_batch
from .work import item_hash, render_item, run_job, warm_up

__all__ = ["BatchError", "BatchResult", "DaskExecutor", "InlineExecutor", "Item", "LocalExecutor",
           "SIDECAR_SUFFIX", "SUMMARY_NAME", "check_scheduler_address", "count_line", "find_meshes",
           "group_jobs", "item_hash", "plan_items", "render_item", "run_batch", "run_job", "warm_up"]
