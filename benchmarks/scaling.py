"""Part 3: how the frame time grows with triangles, pixels, overdraw and threads, split into stages.

- triangles: UV spheres uv_sphere(n, 2n) (4 n (n - 1) triangles, 1k .. 4M) at a fixed resolution,
  so the covered pixels stay the same while the triangle count grows;
- resolution: a fixed icosphere from 256x256 to 3840x2160;
- overdraw: N full-frame-ish layers (8x8-quad grids facing the camera, each covering the same
  screen rectangle) drawn back to front (every layer overwrites: the worst case) and front to back;
- threads: 1 and 2, interleaved in the same loop, with the images checked bit-identical.

Stages are render_frame's stats["seconds"] (prepare, transform, clip_cull, vertex_shade, raster,
shade) plus two measured here on the finished frame: resolve (polyshade.image.to_output: clamp,
quantise) and encode (PNG bytes through polyshade.image.encode). The frame time is render_frame's
wall time; resolve and encode are reported beside it, not inside it.
"""
import contextlib
import math
import time

import numpy as np

from . import common
from .common import fmt, fmt_ms, log, markdown_table, short_count
from .partner import Partner

EXTRA_STAGES = ("resolve", "encode")


def layers(n, width, height, order="back_to_front", grid=8, eye_z=3.0, fov_y=45.0, span=1.5, fill=0.7):
    """(vertices, triangles) of n square-ish grids in planes z = 0 .. -span, each covering the same
    screen rectangle (`fill` of the frame's width and height), wound to face the camera on +z."""
    aspect = width / height
    t = math.tan(math.radians(fov_y) / 2.0)
    zs = [0.0] if n == 1 else [-span * k / (n - 1) for k in range(n)]  # k = 0 is the nearest
    if order == "back_to_front":
        zs = zs[::-1]
    u = np.linspace(-1.0, 1.0, grid + 1)
    gx, gy = np.meshgrid(u, u)
    ids = np.arange((grid + 1) ** 2).reshape(grid + 1, grid + 1)
    a, b, c, d = ids[:-1, :-1], ids[:-1, 1:], ids[1:, 1:], ids[1:, :-1]
    # Rows of gy increase with y: (a, b, c) runs counter-clockwise seen from +z.
    quad = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], -2).reshape(-1, 3)
    verts, tris = [], []
    for k, z in enumerate(zs):
        half_h = fill * (eye_z - z) * t
        half_w = half_h * aspect
        v = np.stack([gx.ravel() * half_w, gy.ravel() * half_h, np.full(gx.size, z)], axis=1)
        tris.append(quad + k * v.shape[0])
        verts.append(v)
    return np.concatenate(verts), np.concatenate(tris).astype(np.int32)


def extra_stage_times(frame, scene, repeats=3):
    """{resolve, encode: median seconds} on a finished frame. A frame timed into the 8-bit
    framebuffer (common.render_timer) was quantised in its shade stage: its resolve is 0 here."""
    from polyshade.image import encode, to_output

    if frame.image is not None:
        img, resolve = frame.image, 0.0
    else:
        times_r, img = common.time_call(lambda: to_output(frame.intensity, frame.coverage, srgb=scene.srgb),
                                        repeats, warmup=1)
        resolve = common.median(times_r)
    times_e, _ = common.time_call(lambda: encode(img, "frame.png"), repeats, warmup=1)
    return {"resolve": resolve, "encode": common.median(times_e)}


def _rows(kind, mesh, scenes, threads, repeats, label, extra_stages=True, **fields):
    """Rows of one mesh in several scenes (modes), timed interleaved in one loop."""
    recs = {i: common.StatsRecorder(common.render_timer(mesh, sc, threads)) for i, sc in enumerate(scenes)}
    for rec in recs.values():
        rec()
        rec.reset()
    all_times, frames = common.time_interleaved(recs, repeats, warmup=0)
    rows = []
    for i, scene in enumerate(scenes):
        times, frame = all_times[i], frames[i]
        stages = common.stage_medians(recs[i].stats)
        if extra_stages:
            stages.update(extra_stage_times(frame, scene))
        st = frame.stats
        row = {"kind": kind, "label": label, "mode": scene.mode, "width": scene.width, "height": scene.height,
               "pixels": scene.width * scene.height, "threads": threads, "seconds": common.median(times),
               "seconds_min": min(times), "seconds_all": times, "stages": stages,
               "triangles": int(mesh.triangles.shape[0])}
        for k in ("triangles_drawn", "back_face_culled", "outside_view", "no_pixel", "clipped",
                  "pixels_covered", "samples_covered", "samples_written", "overdraw"):
            row[k] = st.get(k)
        row.update(fields)
        rows.append(row)
    return rows


def run(cfg, threads=common.DEFAULT_THREADS):
    from polyshade import primitives

    rows = []
    w, h = cfg.scaling_size
    # Triangles.
    for n in cfg.tri_sweep:
        t0 = time.perf_counter()
        verts, tris = primitives.uv_sphere(n, 2 * n)
        mesh = common.prepare_mesh(verts, tris)
        prep = time.perf_counter() - t0
        new = _rows("triangles", mesh, [common.make_scene(m, w, h) for m in cfg.scaling_modes], threads,
                    cfg.repeats, f"uv{n}x{2 * n}", prepare_seconds=prep)
        rows += new
        log(f"  scaling triangles {short_count(mesh.triangles.shape[0]):>6s} (prepared in {prep:.2f} s) "
            + "  ".join(f"{r['mode']} {r['seconds'] * 1e3:.1f} ms" for r in new))
        del mesh, verts, tris
    # Resolution.
    mesh = common.prepare_mesh(*primitives.icosphere(cfg.res_mesh_level))
    for rw, rh in cfg.res_sweep:
        new = _rows("resolution", mesh, [common.make_scene(m, rw, rh) for m in cfg.scaling_modes], threads,
                    cfg.repeats, f"ico{cfg.res_mesh_level}")
        rows += new
        log(f"  scaling resolution {rw}x{rh} " + "  ".join(f"{r['mode']} {r['seconds'] * 1e3:.1f} ms" for r in new))
    # Overdraw.
    ow, oh = cfg.overdraw_size
    for order in ("back_to_front", "front_to_back"):
        for n in cfg.overdraw_layers:
            lmesh = common.prepare_mesh(*layers(n, ow, oh, order=order))
            new = _rows("overdraw", lmesh, [common.make_scene(m, ow, oh) for m in cfg.scaling_modes], threads,
                        cfg.repeats, f"{n} layers", layers=n, order=order)
            rows += new
            log(f"  scaling overdraw {order} {n:3d} (overdraw {new[0]['overdraw']:.2f}) "
                + "  ".join(f"{r['mode']} {r['seconds'] * 1e3:.1f} ms" for r in new))
    return rows


def thread_scenes(cfg):
    """[(label, mesh factory, width, height)] for the thread comparison."""
    from polyshade import primitives

    w, h = cfg.scaling_size
    n_big = cfg.tri_sweep[-1]
    rw, rh = cfg.res_sweep[-1]
    out = [
        (f"ico{cfg.res_mesh_level} {w}x{h}", lambda: primitives.icosphere(cfg.res_mesh_level), w, h),
        (f"ico{cfg.res_mesh_level} {rw}x{rh} (pixel-bound)", lambda: primitives.icosphere(cfg.res_mesh_level), rw, rh),
        (f"uv{n_big}x{2 * n_big} {w}x{h} (triangle-bound)", lambda: primitives.uv_sphere(n_big, 2 * n_big), w, h),
        (f"{cfg.overdraw_layers[-1]} layers back to front {w}x{h}",
         lambda: layers(cfg.overdraw_layers[-1], w, h), w, h),
    ]
    return out


def run_threads(cfg):
    """Rows of 1 vs 2 (cfg.thread_counts) threads, interleaved, per scene and mode; with
    cfg.thread_partner, rounds of two one-thread frames at once in two processes beside them
    (benchmarks/partner.py: the machine's own two-core speed-up)."""
    from polyshade import workers

    rows = []
    for index, (label, factory, w, h) in enumerate(thread_scenes(cfg)):
        mesh = common.prepare_mesh(*factory())
        with contextlib.ExitStack() as stack:
            partner = stack.enter_context(Partner(cfg.name, index)) if cfg.thread_partner else None
            for mode in cfg.scaling_modes:
                scene = common.make_scene(mode, w, h)
                recs = {n: common.StatsRecorder(common.render_timer(mesh, scene, n)) for n in cfg.thread_counts}
                fns = dict(recs)
                at_once = []
                if partner is not None:
                    partner.prepare(mode)
                    one = common.render_timer(mesh, scene, 1)

                    def frame_at_once(mode=mode, one=one):
                        workers.rest()  # no pool thread polling on the partner's core
                        at_once.append(partner.frame_at_once(mode, one))

                    fns["at once"] = frame_at_once
                for fn in fns.values():
                    fn()
                for r in recs.values():
                    r.reset()
                at_once.clear()
                times, frames = common.time_interleaved(fns, cfg.thread_repeats, warmup=0)
                base = frames[cfg.thread_counts[0]]
                # The timed frames are 8-bit framebuffers (common.render_timer): compare those bytes, and
                # the covered-pixel counts (they keep no depth buffer to compare).
                assert base.image is not None, "the thread comparison needs the 8-bit framebuffer"
                identical = all(np.array_equal(base.image, frames[n].image)
                                and base.stats["pixels_covered"] == frames[n].stats["pixels_covered"]
                                for n in cfg.thread_counts)
                for n in cfg.thread_counts:
                    row = {"kind": "threads", "label": label, "mode": mode, "width": w, "height": h,
                           "threads": n, "seconds": common.median(times[n]), "seconds_all": times[n],
                           "stages": common.stage_medians(recs[n].stats), "identical": identical,
                           "triangles": int(mesh.triangles.shape[0])}
                    if n == 1 and at_once:
                        row["at_once_all"] = at_once
                        # Each process's frame, both rendering at once: their mean per round.
                        row["at_once_seconds"] = common.median([(a + b) / 2 for a, b in at_once])
                    rows.append(row)
                t1, t2 = (common.median(times[n]) for n in cfg.thread_counts[:2])
                machine = (f"  two 1-thread processes at once {rows[-2]['at_once_seconds'] * 1e3:8.1f} ms "
                           f"(machine x{2 * t1 / rows[-2]['at_once_seconds']:.2f})" if at_once else "")
                log(f"  threads {label:40s} {mode:8s} {t1 * 1e3:8.1f} / {t2 * 1e3:8.1f} ms  x{t1 / t2:.2f}  "
                    f"identical={identical}{machine}")
        del mesh
    return rows


# --------------------------------------------------------------------------------------------------
# Fits and tables


def stage_names(rows):
    names = []
    for r in rows:
        for k in r["stages"]:
            if k not in names and k not in EXTRA_STAGES:
                names.append(k)
    return names + [k for k in EXTRA_STAGES if any(k in r["stages"] for r in rows)]


def fits(rows):
    """{(kind, mode): {...}} growth exponents of frame time and of each stage, and linear costs."""
    out = {}
    for kind, xkey in (("triangles", "triangles"), ("resolution", "pixels"), ("overdraw", "samples_covered")):
        for mode in sorted({r["mode"] for r in rows if r["kind"] == kind}):
            for order in ("back_to_front", "front_to_back") if kind == "overdraw" else (None,):
                sel = [r for r in rows if r["kind"] == kind and r["mode"] == mode
                       and (order is None or r.get("order") == order)]
                if len(sel) < 2:
                    continue
                sel.sort(key=lambda r: r[xkey])
                x = [r[xkey] for r in sel]
                y = [r["seconds"] for r in sel]
                upper = sel[len(sel) // 2:]
                a, b = common.linear_fit(x, y)
                f = {"x": xkey, "exponent_all": common.loglog_slope(x, y),
                     "exponent_upper": common.loglog_slope([r[xkey] for r in upper], [r["seconds"] for r in upper]),
                     "upper_from": upper[0][xkey], "intercept_s": a, "per_unit_s": b,
                     "stage_exponents_upper": {s: common.loglog_slope([r[xkey] for r in upper],
                                                                      [r["stages"].get(s, 0.0) for r in upper])
                                               for s in stage_names(sel)}}
                if kind == "overdraw":
                    f["exponent_layers"] = common.loglog_slope([r["layers"] for r in sel], y)
                out[(kind, mode, order)] = f
    return out


def joint_model(rows):
    """Per mode, least squares t = c0 + c_tri * triangles + c_px * pixels + c_sample * samples over
    the triangle, resolution and overdraw sweeps; with each row's relative residual."""
    out = {}
    for mode in sorted({r["mode"] for r in rows if r["kind"] != "threads"}):
        sel = [r for r in rows if r["mode"] == mode and r["kind"] in ("triangles", "resolution", "overdraw")]
        if len(sel) < 5:
            continue
        A = np.array([[1.0, r["triangles"], r["pixels"], r["samples_covered"] or 0] for r in sel])
        y = np.array([r["seconds"] for r in sel])
        # Relative least squares (divide by y): the small frames count as much as the big ones.
        coef, *_ = np.linalg.lstsq(A / y[:, None], np.ones_like(y), rcond=None)
        pred = A @ coef
        resid = (y - pred) / y
        out[mode] = {"c0_s": coef[0], "per_triangle_s": coef[1], "per_pixel_s": coef[2], "per_sample_s": coef[3],
                     "rows": [(r["kind"], r["label"], r["width"], r["height"], r.get("order"), r["seconds"], p, e)
                              for r, p, e in zip(sel, pred, resid)]}
    return out


def stage_table(rows, kind, xlabel, xfmt):
    sel = [r for r in rows if r["kind"] == kind]
    names = stage_names(sel)
    header = [xlabel, "mode", "frame ms (median)"] + [f"{s} ms" for s in names] + ["drawn tris", "covered px", "overdraw"]
    body = []
    for r in sel:
        body.append([xfmt(r), r["mode"], fmt_ms(r["seconds"], 2)] + [fmt_ms(r["stages"].get(s), 2) for s in names]
                    + [fmt(r.get("triangles_drawn")), fmt(r.get("pixels_covered")), fmt(r.get("overdraw"), 2)])
    return markdown_table(header, body)


def fits_markdown(fit, joint):
    lines = []
    unit = {"triangles": ("triangle", 1e9, "ns"), "pixels": ("pixel of the frame", 1e9, "ns"),
            "samples_covered": ("covered sample", 1e9, "ns")}
    header = ["sweep", "mode", "exponent (all points)", "exponent (upper half)", "fixed cost ms",
              "marginal cost", "stage exponents (upper half)"]
    body = []
    for (kind, mode, order), f in fit.items():
        name, scale, u = unit[f["x"]]
        sweep = kind if order is None else f"{kind} ({order.replace('_', ' ')})"
        extra = f", vs layers {f['exponent_layers']:.2f}" if "exponent_layers" in f else ""
        body.append([sweep, mode, f"{f['exponent_all']:.2f}{extra}",
                     f"{f['exponent_upper']:.2f} (from {short_count(f['upper_from'])})",
                     f"{f['intercept_s'] * 1e3:.1f}", f"{f['per_unit_s'] * scale:.1f} {u} per {name}",
                     ", ".join(f"{s} {v:.2f}" for s, v in f["stage_exponents_upper"].items() if math.isfinite(v))])
    lines.append(markdown_table(header, body))
    if joint:
        lines.append("\nJoint linear model per mode over the three sweeps, t = c0 + a·triangles + b·pixels + "
                     "c·covered samples (relative least squares):\n\n")
        jb = []
        for mode, j in joint.items():
            res = [abs(r[-1]) for r in j["rows"]]
            worst = max(j["rows"], key=lambda r: abs(r[-1]))
            jb.append([mode, f"{j['c0_s'] * 1e3:.1f}", f"{j['per_triangle_s'] * 1e9:.1f}",
                       f"{j['per_pixel_s'] * 1e9:.2f}", f"{j['per_sample_s'] * 1e9:.2f}",
                       f"{np.median(res) * 100:.0f}%",
                       f"{worst[-1] * 100:+.0f}% ({worst[0]} {worst[1]} {worst[2]}x{worst[3]}"
                       f"{' ' + worst[4].replace('_', ' ') if worst[4] else ''})"])
        lines.append(markdown_table(["mode", "c0 ms", "ns / triangle", "ns / pixel", "ns / covered sample",
                                     "median abs residual", "worst residual (measured vs model)"], jb))
    return "".join(lines)


THREADS_MACHINE_NOTE = (
    "'two 1-thread processes at once': in the same rounds, this process and a second one "
    "(benchmarks/partner.py) each render the same 1-thread frame, started on the same clock reading; the "
    "median over rounds of their two frame times' mean. 'machine's speed-up' = 2 x median(1 thread) / that: "
    "what two independent frames on the two cores gain on this machine at the time, the most a two-thread "
    "frame could gain; 'of the machine's' = speed-up / machine's speed-up.")


def threads_table(rows):
    by = {}
    for r in rows:
        by.setdefault((r["label"], r["mode"]), {})[r["threads"]] = r
    with_machine = any("at_once_seconds" in d.get(1, {}) for d in by.values())
    header = ["scene", "mode", "1 thread ms", "2 threads ms", "speed-up", "raster speed-up", "shade speed-up",
              "images identical"]
    if with_machine:
        header[5:5] = ["two 1-thread processes at once ms", "machine's speed-up", "of the machine's"]
    body = []
    for (label, mode), d in by.items():
        if 1 not in d or 2 not in d:
            continue
        a, b = d[1], d[2]

        def sp(stage):
            x, y = a["stages"].get(stage), b["stages"].get(stage)
            return f"{x / y:.2f}x" if x and y else "-"

        speedup = a["seconds"] / b["seconds"]
        line = [label, mode, fmt_ms(a["seconds"]), fmt_ms(b["seconds"]), f"{speedup:.2f}x", sp("raster"), sp("shade"),
                "yes" if a["identical"] else "**NO**"]
        if with_machine:
            both = a.get("at_once_seconds")
            machine = 2 * a["seconds"] / both if both else None
            line[5:5] = [fmt_ms(both) if both else "-", f"{machine:.2f}x" if machine else "-",
                         f"{speedup / machine:.0%}" if machine else "-"]
        body.append(line)
    return markdown_table(header, body)
