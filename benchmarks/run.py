"""polyshade's benchmark suite: one command runs it all and writes Markdown tables, CSV/JSON data and
PNG plots, each with a provenance header.

    python -m benchmarks.run --quick            # < 1 minute, what CI runs (tests/test_benchmarks.py)
    python -m benchmarks.run --full             # the whole suite, < 30 minutes on a 2-core machine

See benchmarks/README.md for what each part measures and how the peer (llvmpipe) is installed.
"""
import argparse
import contextlib
import shlex
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script: python benchmarks/run.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    __package__ = "benchmarks"  # noqa: A001

from benchmarks import common  # noqa: E402
from benchmarks.common import Config, fmt, fmt_ms, log, markdown_table, short_count  # noqa: E402

PARTS = ("accuracy", "scaling", "threads", "peers", "jit", "process")

FULL = Config(
    name="full",
    repeats=7,
    accuracy_sizes=((512, 512), (1920, 1080)),
    ico_levels=tuple(range(8)),
    uv_sweep=((4, 8), (8, 16), (16, 32), (32, 64), (64, 128), (128, 256), (256, 512)),
    ellipsoid_levels=tuple(range(8)),
    torus_sweep=((12, 6), (24, 12), (48, 24), (96, 48), (192, 96), (384, 192)),
    heatmaps=(("sphere", "ico2", "flat"), ("sphere", "ico2", "gouraud"), ("sphere", "ico2", "phong"),
              ("sphere", "ico4", "gouraud"), ("sphere", "ico4", "phong"), ("sphere", "uv16x32", "phong"),
              ("ellipsoid", "ico3", "gouraud"), ("torus", "torus48x24", "phong")),
    scaling_size=(1920, 1080),
    tri_sweep=(16, 32, 64, 128, 256, 512, 1024),
    scaling_modes=("none", "flat", "gouraud", "phong"),
    res_sweep=((256, 256), (512, 512), (1024, 1024), (1280, 720), (1920, 1080), (2560, 1440), (3840, 2160)),
    res_mesh_level=6,
    overdraw_layers=(1, 2, 4, 8, 16, 32),
    overdraw_size=(1920, 1080),
    thread_counts=(1, 2),
    thread_repeats=21,
    thread_partner=True,
    peer_scenes=tuple([("ico7", "ico", 7, m, 1920, 1080) for m in common.MODES]
                      + [("ico8", "ico", 8, m, 1920, 1080) for m in common.MODES]
                      + [("ico5", "ico", 5, m, 512, 512) for m in common.MODES]
                      + [("torus192x96", "torus", (192, 96), m, 1920, 1080) for m in ("gouraud", "phong")]
                      + [("16 layers", "layers", 16, m, 1920, 1080) for m in ("gouraud", "phong")]),
    peer_thread_scenes=(("ico7", "ico", 7, "gouraud", 1920, 1080), ("ico7", "ico", 7, "phong", 1920, 1080),
                        ("ico8", "ico", 8, "gouraud", 1920, 1080), ("ico8", "ico", 8, "phong", 1920, 1080),
                        ("16 layers", "layers", 16, "phong", 1920, 1080)),
    peer_repeats=21,
    jit=True,
)

QUICK = Config(
    name="quick",
    repeats=2,
    accuracy_sizes=((128, 128), (192, 108)),
    ico_levels=(0, 1, 2, 3),
    uv_sweep=((4, 8), (8, 16), (16, 32)),
    ellipsoid_levels=(0, 1, 2),
    torus_sweep=((12, 6), (24, 12)),
    heatmaps=(("sphere", "ico2", "gouraud"), ("sphere", "ico2", "phong")),
    scaling_size=(320, 180),
    tri_sweep=(8, 16, 32),
    scaling_modes=("gouraud", "phong"),
    res_sweep=((64, 64), (128, 128), (320, 180)),
    res_mesh_level=3,
    overdraw_layers=(1, 4),
    overdraw_size=(320, 180),
    thread_counts=(1, 2),
    thread_repeats=2,
    thread_partner=True,
    peer_scenes=(("ico3", "ico", 3, "gouraud", 192, 108), ("ico3", "ico", 3, "phong", 192, 108)),
    peer_thread_scenes=(("ico3", "ico", 3, "phong", 128, 128),),
    peer_repeats=3,
    jit=False,
)


def header(title, extra=None):
    import os

    extra = dict(extra or {})
    extra["load average when written"] = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return f"# {title}\n\n" + common.provenance_markdown(extra) + "\n"


def write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    log(f"wrote {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.split("\n")[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="small sweep, < 1 minute (the default)")
    g.add_argument("--full", action="store_true", help="the whole suite (< 30 minutes on 2 cores)")
    ap.add_argument("--out", type=Path, default=None,
                    help="results folder (default: benchmarks/results for --full, benchmarks/results/tmp/quick "
                         "for --quick)")
    ap.add_argument("--parts", default=",".join(PARTS),
                    help=f"comma-separated subset of {','.join(PARTS)} (default: all)")
    ap.add_argument("--no-plots", action="store_true", help="tables only")
    ap.add_argument("--threads", type=int, default=common.DEFAULT_THREADS,
                    help="threads for everything but the thread comparison (default: %(default)s)")
    args = ap.parse_args(argv)
    cfg = FULL if args.full else QUICK
    out = args.out or (common.REPO_ROOT / "benchmarks" / "results" / ("." if args.full else "tmp/quick"))
    out = out.resolve()
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    unknown = set(parts) - set(PARTS)
    if unknown:
        ap.error(f"unknown part(s) {', '.join(sorted(unknown))}; choose from {', '.join(PARTS)}")
    command = "python -m benchmarks.run " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    common.set_command(command.strip())
    t_start = time.perf_counter()
    want_plots = not args.no_plots
    from benchmarks import plots

    if want_plots and not plots.available():
        log("plots skipped: matplotlib is not installed (`pip install -e .[bench]`)")
        want_plots = False
    log(f"polyshade benchmarks, {cfg.name} mode, results in {out}")
    warm = common.warm_up_kernels(args.threads)
    log(f"kernels warmed up in {warm:.1f} s (compile or cache load; not part of any timing)")
    report = {"sections": [], "timings": {}}
    data = {"config": cfg.name}
    scaling_rows, thread_rows = [], []

    with _part(report, 'jit', out):
        if "jit" in parts and cfg.jit:
            from benchmarks import jit

            t0 = time.perf_counter()
            log("JIT compile time (fresh processes, empty NUMBA_CACHE_DIR) ...")
            j = jit.run(args.threads)
            data["jit"] = j
            text = header("JIT compile time") + jit.__doc__.strip() + "\n\n" + jit.table(j)
            write(out / "jit.md", text)
            report["sections"].append(("JIT compile time", jit.table(j), "jit.md"))
            report["timings"]["jit"] = time.perf_counter() - t0
        elif "jit" in parts:
            log("JIT compile time: skipped in quick mode (nine fresh processes, six of them compiling everything); "
                "run --full or --parts jit --full")

    with _part(report, 'process', out):
        if "process" in parts and cfg.jit:
            from benchmarks import process

            t0 = time.perf_counter()
            log("whole processes (warm render, --help, mesh preparation, peak memory) ...")
            pr = process.run()
            data["process"] = pr
            write(out / "process.md", header("Whole processes") + process.__doc__.strip() + "\n\n"
                  + process.table(pr))
            report["sections"].append(("Whole processes", process.table(pr), "process.md"))
            report["timings"]["process"] = time.perf_counter() - t0
        elif "process" in parts:
            log("whole processes: skipped in quick mode (about a minute of child processes); run --full")

    with _part(report, 'accuracy', out):
        if "accuracy" in parts:
            from benchmarks import accuracy

            t0 = time.perf_counter()
            log("time against error ...")
            rows, heat = accuracy.run(cfg, args.threads)
            data["accuracy"] = rows
            text = header("Time against error") + accuracy.__doc__.strip() + "\n\n"
            text += ("Columns: median warm frame time of render_frame (mesh prepared once) over "
                     f"{cfg.repeats} repeats after a warm-up; SPEC.md's MAE, max and PSNR over pixels covered in "
                     "both images, with the pixels covered only in the render / only in the ray-cast counted "
                     "apart; 'PSNR incl. silhouette' also counts those pixels (background where uncovered); "
                     "highlight figures over the ray-cast's specular highlight (specular >= 0.1); Mach band = "
                     "mean |second difference| of the error (polyshade.metrics.mach_band_measure).\n\n")
            text += "## Conclusions (computed from the rows below)\n" + accuracy.conclusions(rows) + "\n"
            text += "## Modes compared\n\n" + accuracy.mode_summary(rows) + "\n"
            for w, h in cfg.accuracy_sizes:
                text += f"## {w}x{h}\n\n" + accuracy.table(rows, w, h) + "\n"
            plot_lines = ""
            if want_plots:
                for w, h in cfg.accuracy_sizes:
                    p1 = plots.time_vs_error(rows, (w, h), out / f"time_vs_error_{w}x{h}.png")
                    p2 = plots.highlight_mach(rows, (w, h), out / f"highlight_mach_{w}x{h}.png")
                    plot_lines += f"![error against time {w}x{h}]({p1.name})\n\n![highlight and Mach band {w}x{h}]({p2.name})\n\n"
                size = cfg.accuracy_sizes[0]
                maps = {k[:3]: v for k, v in heat.items() if k[3] == size}
                p3 = plots.heatmaps(maps, out / "heatmaps.png",
                                    title=f"|render - ray-cast| at {size[0]}x{size[1]}, max over R, G, B (8-bit units)")
                if p3:
                    plot_lines += f"![error heat maps]({p3.name})\n\n"
            text += "## Plots\n\n" + plot_lines
            write(out / "time_vs_error.md", text)
            header_csv, body = accuracy.csv_rows(rows)
            common.write_csv(out / "data" / "time_vs_error.csv", header_csv, body)
            big = max(cfg.accuracy_sizes, key=lambda s: s[0] * s[1])
            report["accuracy"] = (rows, big)
            report["sections"].append(("Time against error: conclusions", accuracy.conclusions(rows), "time_vs_error.md"))
            report["plots_accuracy"] = plot_lines
            report["timings"]["accuracy"] = time.perf_counter() - t0

    with _part(report, 'scaling', out):
        if "scaling" in parts:
            from benchmarks import scaling

            t0 = time.perf_counter()
            log("scaling ...")
            scaling_rows = scaling.run(cfg, args.threads)
            report["timings"]["scaling"] = time.perf_counter() - t0

    with _part(report, 'threads', out):
        if "threads" in parts:
            from benchmarks import scaling

            t0 = time.perf_counter()
            log("threads ...")
            thread_rows = scaling.run_threads(cfg)
            report["timings"]["threads"] = time.perf_counter() - t0

    with _part(report, 'scaling report', out):
        if scaling_rows or thread_rows:
            from benchmarks import scaling

            data["scaling"] = scaling_rows
            data["threads"] = thread_rows
            text = header("Scaling") + scaling.__doc__.strip() + "\n\n"
            fit_md = ""
            if scaling_rows:
                fit = scaling.fits(scaling_rows)
                joint = scaling.joint_model(scaling_rows)
                fit_md = scaling.fits_markdown(fit, joint)
                text += ("## Growth exponents\n\nExponent = slope of log(frame time) against log(x), x = triangles "
                         "(triangle sweep), pixels of the frame (resolution sweep), covered samples (overdraw "
                         "sweep); 'upper half' fits the larger half of the points only (the asymptotic growth). "
                         "Fixed and marginal cost from a straight-line fit t = a + b x.\n\n" + fit_md + "\n")
                w, h = cfg.scaling_size
                text += f"## Triangles (UV spheres, {w}x{h})\n\n" + scaling.stage_table(
                    scaling_rows, "triangles", "triangles", lambda r: fmt(r["triangles"])) + "\n"
                prep = {r["triangles"]: r["prepare_seconds"] for r in scaling_rows if r["kind"] == "triangles"}
                text += ("Mesh preparation (Mesh.from_arrays + shading normals, once per mesh, one run): "
                         + ", ".join(f"{short_count(t)} {s:.2f} s" for t, s in prep.items()) + "\n\n")
                text += f"## Resolution (ico{cfg.res_mesh_level})\n\n" + scaling.stage_table(
                    scaling_rows, "resolution", "size", lambda r: f"{r['width']}x{r['height']}") + "\n"
                ow, oh = cfg.overdraw_size
                text += f"## Overdraw (layers, {ow}x{oh})\n\n" + scaling.stage_table(
                    scaling_rows, "overdraw", "layers, order", lambda r: f"{r['layers']} {r['order'].replace('_', ' ')}") + "\n"
            if thread_rows:
                text += (f"## Threads\n\n1 and 2 threads interleaved in one loop, {cfg.thread_repeats} rounds; "
                         "speed-up = median(1 thread) / "
                         "median(2 threads); 'images identical' compares the 8-bit images bit for bit and the covered-pixel counts.\n\n"
                         + scaling.THREADS_MACHINE_NOTE + "\n\n"
                         + scaling.threads_table(thread_rows) + "\n")
            plot_lines = ""
            if want_plots:
                for p in plots.scaling(scaling_rows, out / "scaling"):
                    plot_lines += f"![{p.stem}]({p.name})\n\n"
                p = plots.threads(thread_rows, out / "threads.png") if thread_rows else None
                if p:
                    plot_lines += f"![threads]({p.name})\n\n"
            text += "## Plots\n\n" + plot_lines
            write(out / "scaling.md", text)
            csv_header = ["kind", "label", "mode", "width", "height", "threads", "order", "triangles", "seconds_median",
                          "triangles_drawn", "pixels_covered", "samples_covered", "overdraw"]
            stages = scaling.stage_names(scaling_rows + thread_rows)
            body = [[r["kind"], r["label"], r["mode"], r["width"], r["height"], r["threads"], r.get("order", ""),
                     r["triangles"], r["seconds"], r.get("triangles_drawn"), r.get("pixels_covered"),
                     r.get("samples_covered"), r.get("overdraw")] + [r["stages"].get(s) for s in stages]
                    for r in scaling_rows + thread_rows]
            common.write_csv(out / "data" / "scaling.csv", csv_header + [f"stage_{s}_s" for s in stages], body)
            report["sections"].append(("Scaling: growth exponents", fit_md, "scaling.md"))
            if thread_rows:
                report["sections"].append(("Threads", scaling.threads_table(thread_rows), "scaling.md"))
            report["plots_scaling"] = plot_lines

    with _part(report, 'peers', out):
        if "peers" in parts:
            from benchmarks import peers

            t0 = time.perf_counter()
            log("peers (llvmpipe through moderngl) ...")
            res = peers.run(cfg, args.threads)
            data["peers"] = res
            if res["skipped"]:
                body = f"**peer llvmpipe skipped: {res['skipped']}**\n"
                extra = None
            else:
                extra = {f"peer {k}": v for k, v in res["info"].items() if k != "diff_example"}
                rows = res["rows"] + res.get("thread_rows", [])
                body = (peers.__doc__.strip() + "\n\n## Time\n\n" + peers.ratio_table(rows)
                        + "\n## Image difference (llvmpipe against polyshade, SPEC's figures)\n\n" + peers.diff_table(rows))
                if res.get("thread_skipped"):
                    body += f"\n**1-thread comparison skipped: {res['thread_skipped']}**\n"
                body += "\n" + peer_notes(rows)
                if want_plots:
                    p = plots.peers(rows, out / "peers.png")
                    worst = sorted(rows, key=lambda r: (-(r["px_over_1"] + r["only_llvmpipe"] + r["only_polyshade"]),
                                                        -r["max_abs"]))[:4]
                    sel = [s for s in cfg.peer_scenes if any(s[0] == r["label"] and s[3] == r["mode"] for r in worst)][:4]
                    maps = peers.difference_maps(sel, args.threads) if sel else {}
                    p2 = plots.heatmaps(maps, out / "peer_difference.png", vmax=4.0,
                                        title="|llvmpipe - polyshade|, max over R, G, B (8-bit units)") if maps else None
                    body += f"\n![peers]({p.name})\n\n" + (f"![peer difference]({p2.name})\n" if p2 else "")
            write(out / "peers.md", header("Peers: Mesa llvmpipe side by side", extra) + body)
            report["sections"].append(("Peers", body if res["skipped"] else
                                       peers.ratio_table(res["rows"] + res.get("thread_rows", [])), "peers.md"))
            report["timings"]["peers"] = time.perf_counter() - t0

    total = time.perf_counter() - t_start
    report["timings"]["total"] = total
    # A subset of the parts writes its summary and data beside the whole suite's, not over them
    # (a --parts peers run once replaced the committed report.md with its one section).
    suffix = "" if set(parts) == set(PARTS) else "_" + "_".join(p for p in PARTS if p in parts)
    common.write_json(out / "data" / f"results{suffix}.json", data)
    write(out / f"report{suffix}.md", summary(cfg, report, parts))
    log(f"done in {total:.0f} s: {out / f'report{suffix}.md'}")
    if report.get("failed"):
        log(f"failed parts: {', '.join(report['failed'])}")
        return 1
    return 0


@contextlib.contextmanager
def _part(report, name, out):
    """Run one part of the suite; a part that fails is reported and the run goes on (one broken
    part must not lose the others)."""
    try:
        yield
    except Exception:  # noqa: BLE001 -- deliberately broad: any failure of a part is reported
        part_failed(report, name, out)


def part_failed(report, name, out):
    """Log a part's traceback and keep it for the report; the run goes on with the next part."""
    import traceback

    tb = traceback.format_exc()
    log(f"PART {name} FAILED:\n{tb}")
    report["sections"].append((f"{name}: FAILED", "```\n" + tb[-4000:] + "```\n", "report.md"))
    report["failed"] = report.get("failed", []) + [name]


def peer_notes(rows):
    """Computed remarks on the image differences."""
    lines = []
    n_cov = sum(r["only_llvmpipe"] + r["only_polyshade"] for r in rows)
    n_both = sum(r["covered_both"] for r in rows)
    worst = max(rows, key=lambda r: r["max_abs"]) if rows else None
    lines.append(f"- Coverage: {n_cov} pixels covered by only one of the two, over {n_both:,} pixels covered by "
                 "both, summed over the scenes.")
    far = [r for r in rows if r["px_over_1"] > 0]
    if far:
        lines.append("- Pixels more than 1 unit apart (SPEC allows 1): " + ", ".join(
            f"{r['label']} {r['mode']} {r['px_over_1']}" for r in far)
            + ". In flat mode these are single pixels whose centre lies within float32 noise of a shared "
              "edge: llvmpipe snaps float32 vertices to its sub-pixel grid, polyshade float64 ones to its own, "
              "and the pixel goes to the neighbouring face (another flat colour).")
    else:
        lines.append("- No pixel is more than 1 unit apart in any scene.")
    if worst is not None:
        lines.append(f"- Largest MAE: {max(r['mae'] for r in rows):.4f} (8-bit units); largest max: "
                     f"{worst['max_abs']:.0f} ({worst['label']} {worst['mode']}).")
    none = [r for r in rows if r["mode"] == "none"]
    if none and any(r["mae"] > 0.1 for r in none):
        lines.append("- Mode none differs by exactly 1 in one channel everywhere: the material colour's red 0.9 "
                     "times 255 is 229.5 in float64 (0.9 is stored as 0.90000000000000002) but 229.49999 in "
                     "float32 (0.899999976): SPEC's halves-round-up gives 230 and 229. SPEC allows this 1 unit.")
    return "\n".join(lines) + "\n"


def summary(cfg, report, parts):
    text = header(f"polyshade benchmark report ({cfg.name})")
    text += ("Medians of repeated runs on a shared, noisy machine; ratios from interleaved runs in the same "
             "process. Details, method and every row: the files linked in each section.\n\n")
    if "accuracy" in report:
        rows, (w, h) = report["accuracy"]
        sel = [r for r in rows if (r["width"], r["height"]) == (w, h) and r["surface"] == "sphere"
               and r["family"] == "icosphere"]
        body = [[r["mesh"], fmt(r["triangles"]), r["mode"], fmt_ms(r["seconds"]), fmt(r["mae"], 3), fmt(r["max_abs"], 0),
                 fmt(r["psnr"], 1), f"{r['only_image']}/{r['only_reference']}", fmt(r["hl_mae"], 2), fmt(r["mach"], 3)]
                for r in sel]
        text += (f"## Time against error, {w}x{h}, unit sphere, icospheres (all surfaces: time_vs_error.md)\n\n"
                 + markdown_table(["mesh", "triangles", "mode", "ms", "MAE", "max", "PSNR dB", "only img/ref px",
                                   "highlight MAE", "Mach band"], body) + "\n")
    for title, body, link in report["sections"]:
        text += f"## {title} ([details]({link}))\n\n{body}\n"
    for key in ("plots_accuracy", "plots_scaling"):
        if report.get(key):
            text += report[key]
    text += "## Run time of the suite\n\n" + ", ".join(f"{k} {v:.0f} s" for k, v in report["timings"].items()) + "\n"
    return text


if __name__ == "__main__":
    sys.exit(main())
