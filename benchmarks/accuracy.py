"""Part 1: run time against error.

Ground truth is the exact per-pixel ray-cast of the smooth surface (polyshade.reference), lit by the
same illumination function the renderer uses, so that every difference is tessellation and
interpolation. Surfaces: the unit sphere (icosphere levels and a UV-sphere sweep), the ellipsoid
with radii (1.2, 0.8, 0.6) (stretched icospheres) and the torus R = 1, r = 0.35 seen from above at
an angle (saddles and self-occlusion). For every mode x mesh x resolution: the median warm frame
time and SPEC.md's error figures, the error inside the specular highlight alone, and the Mach-band
measure (polyshade.metrics).

Mode `none` draws every covered pixel in the material colour, so it is compared against the unlit
ray-cast (coverage x colour): its error is silhouette error only, and it is left out of the
"cheapest configuration reaching X dB" conclusions, which are about lit images.
"""
import math

import numpy as np

from . import common
from .common import fmt, fmt_ms, log, markdown_table, short_count

ELLIPSOID_RADII = (1.2, 0.8, 0.6)
TORUS_RADII = (1.0, 0.35)
SURFACE_EYES = {"sphere": (0.0, 0.0, 3.0), "ellipsoid": (0.0, 0.0, 3.0), "torus": (0.0, -2.0, 2.6)}
THRESHOLDS_DB = (30.0, 40.0, 50.0)


def meshes(cfg):
    """[(surface, family, label, generator)] of the run; generator() -> (vertices, triangles)."""
    from polyshade import primitives as p

    out = [("sphere", "icosphere", f"ico{lv}", (lambda lv=lv: p.icosphere(lv))) for lv in cfg.ico_levels]
    out += [("sphere", "uv_sphere", f"uv{a}x{b}", (lambda a=a, b=b: p.uv_sphere(a, b))) for a, b in cfg.uv_sweep]
    out += [("ellipsoid", "icosphere", f"ico{lv}", (lambda lv=lv: p.ellipsoid(lv, ELLIPSOID_RADII)))
            for lv in cfg.ellipsoid_levels]
    out += [("torus", "torus", f"torus{a}x{b}", (lambda a=a, b=b: p.torus(*TORUS_RADII, a, b)))
            for a, b in cfg.torus_sweep]
    return out


def references(surface, width, height):
    """(lit intensity, coverage, specular-only intensity, unlit intensity) of the exact surface."""
    from polyshade import reference as ref
    from polyshade.kernels.lighting import pack_lighting
    from polyshade.scene import resolve_camera

    scene = common.make_scene("phong", width, height, eye=SURFACE_EYES[surface])
    camera = resolve_camera(scene.camera, np.full(3, -1.0), np.full(3, 1.0))
    material, lights = pack_lighting(scene, np.asarray(camera.eye, dtype=np.float64))
    spec_material = ref.specular_only_material(material)

    def cast(mat):
        if surface == "sphere":
            return ref.raycast_sphere((0.0, 0.0, 0.0), 1.0, camera, width, height, mat, lights)
        if surface == "ellipsoid":
            return ref.raycast_ellipsoid((0.0, 0.0, 0.0), ELLIPSOID_RADII, camera, width, height, mat, lights)
        return ref.raycast_torus((0.0, 0.0, 0.0), *TORUS_RADII, camera, width, height, mat, lights)

    lit, coverage = cast(material)
    spec, _ = cast(spec_material)
    unlit = np.zeros_like(lit)
    unlit[coverage] = scene.material.color
    return lit, coverage, spec, unlit


def union_psnr(intensity, coverage, reference, reference_coverage, background=(0.0, 0.0, 0.0)):
    """PSNR over the pixels covered in either image, an uncovered pixel taking the background: a
    stricter figure than SPEC's (which leaves coverage mismatch out of the PSNR and counts it)."""
    from polyshade.metrics import quantize

    either = coverage | reference_coverage
    if not either.any():
        return math.nan
    bg = np.asarray(background, dtype=np.float64)
    a = np.where(coverage[..., None], intensity, bg)[either]
    b = np.where(reference_coverage[..., None], reference, bg)[either]
    d = quantize(a).astype(np.float64) - quantize(b).astype(np.float64)
    mse = float((d * d).mean())
    return math.inf if mse == 0.0 else 10.0 * math.log10(255.0 ** 2 / mse)


def error_map(intensity, coverage, reference, reference_coverage):
    """(H, W) float: max over R, G, B of |quantised difference| where covered in both, NaN where
    covered in neither, -1 where covered in only one (drawn in its own colour)."""
    from polyshade.metrics import quantize

    d = np.abs(quantize(intensity).astype(np.int32) - quantize(reference).astype(np.int32)).max(axis=-1)
    out = d.astype(np.float64)
    out[~(coverage | reference_coverage)] = np.nan
    out[coverage ^ reference_coverage] = -1.0
    return out


def run(cfg, threads=common.DEFAULT_THREADS):
    """Rows (dicts) of every configuration, plus heat-map arrays {(surface, label, mode, size): map}."""
    from polyshade.metrics import highlight_error, image_error, mach_band_measure
    from polyshade.pipeline import render_frame

    rows, heatmaps = [], {}
    mesh_list = meshes(cfg)
    prepared = {}
    want_heat = set(cfg.heatmaps)
    for width, height in cfg.accuracy_sizes:
        for surface in dict.fromkeys(m[0] for m in mesh_list):
            lit, ref_cov, spec, unlit = references(surface, width, height)
            group = [m for m in mesh_list if m[0] == surface]
            for _, _, label, gen in group:
                if (surface, label) not in prepared:
                    prepared[(surface, label)] = common.prepare_mesh(*gen())
            # Every (mesh, mode) of this surface and size is timed round-robin: each of the `repeats`
            # rounds renders every configuration once (the start rotating), so that a busy spell of
            # the shared machine is spread over all of them instead of spoiling a few.
            scenes = {mode: common.make_scene(mode, width, height, eye=SURFACE_EYES[surface]) for mode in common.MODES}
            recs = {(label, mode): common.StatsRecorder(common.render_timer(prepared[(surface, label)], scenes[mode],
                                                                            threads))
                    for _, _, label, _ in group for mode in common.MODES}
            for rec in recs.values():  # warm-up (first touch of each mesh's per-mode caches)
                rec()
                rec.reset()
            all_times, _ = common.time_interleaved(recs, cfg.repeats, warmup=0, keep_results=False)
            for _, family, label, _ in group:
                mesh = prepared[(surface, label)]
                n_tri = int(mesh.triangles.shape[0])
                for mode in common.MODES:
                    times = all_times[(label, mode)]
                    t_med, stages = common.median(times), common.stage_medians(recs[(label, mode)].stats)
                    # Images do not depend on timing: one more, untimed, in float (the timed frames
                    # are 8-bit framebuffers; the error figures want the intensities).
                    frame = render_frame(prepared[(surface, label)], scenes[mode], threads=threads)
                    target = unlit if mode == "none" else lit
                    err = image_error(frame.intensity, target, frame.coverage, ref_cov)
                    hl = None if mode == "none" else highlight_error(frame.intensity, lit, frame.coverage, ref_cov, spec)
                    mach = mach_band_measure(frame.intensity, target, frame.coverage, ref_cov)
                    rows.append({
                        "surface": surface, "family": family, "mesh": label, "triangles": n_tri,
                        "width": width, "height": height, "mode": mode,
                        "seconds": t_med, "seconds_min": min(times), "seconds_all": times, "stages": stages,
                        "mae": err.mae, "max_abs": err.max_abs, "psnr": err.psnr,
                        "covered_both": err.covered_both, "only_image": err.only_image,
                        "only_reference": err.only_reference,
                        "mismatch_fraction": (err.only_image + err.only_reference) / max(1, int(ref_cov.sum())),
                        "union_psnr": union_psnr(frame.intensity, frame.coverage, target, ref_cov),
                        "hl_mae": hl.mae if hl else math.nan, "hl_max": hl.max_abs if hl else math.nan,
                        "hl_psnr": hl.psnr if hl else math.nan,
                        "mach": mach,
                        "triangles_drawn": frame.stats.get("triangles_drawn"),
                        "pixels_covered": frame.stats.get("pixels_covered"),
                    })
                    if (surface, label, mode) in want_heat:
                        heatmaps[(surface, label, mode, (width, height))] = error_map(
                            frame.intensity, frame.coverage, target, ref_cov)
                    del frame
                log(f"  accuracy {width}x{height} {surface:9s} {label:12s} {short_count(n_tri):>6s} tris  "
                    + "  ".join(f"{r['mode']} {r['seconds'] * 1e3:6.1f} ms {r['psnr']:5.1f} dB"
                                for r in rows[-len(common.MODES):]))
    return rows, heatmaps


# --------------------------------------------------------------------------------------------------
# Conclusions, computed from the rows


def cheapest(rows, threshold, key="psnr", modes=common.LIT_MODES):
    """The row of least median time whose `key` >= threshold among `modes`, or None."""
    ok = [r for r in rows if r["mode"] in modes and r[key] >= threshold]  # NaN compares False
    return min(ok, key=lambda r: r["seconds"]) if ok else None


def pareto(rows, key="psnr", modes=common.LIT_MODES):
    """Rows not dominated by another (faster and at least as accurate), by increasing time."""
    cand = sorted((r for r in rows if r["mode"] in modes), key=lambda r: (r["seconds"], -r[key]))
    front, best = [], -math.inf
    for r in cand:
        if r[key] > best:
            front.append(r)
            best = r[key]
    return front


def groups(rows):
    """{(surface, width, height): rows} in a stable order."""
    out = {}
    for r in rows:
        out.setdefault((r["surface"], r["width"], r["height"]), []).append(r)
    return out


def conclusions(rows):
    """Markdown: for each surface and size, the cheapest configuration reaching 30/40/50 dB (over
    all lit modes, and per mode), by SPEC's PSNR and by the stricter whole-silhouette PSNR."""
    out = []
    for (surface, w, h), grp in groups(rows).items():
        out.append(f"\n**{surface}, {w}x{h}**\n")
        lines = []
        for thr in THRESHOLDS_DB:
            best = cheapest(grp, thr)
            strict = cheapest(grp, thr, key="union_psnr")
            if best is None:
                text = f"- {thr:.0f} dB: no configuration of the sweep reaches it"
            else:
                text = (f"- {thr:.0f} dB: cheapest is **{best['mode']} on {best['mesh']}** "
                        f"({short_count(best['triangles'])} triangles, {best['seconds'] * 1e3:.1f} ms, "
                        f"{best['psnr']:.1f} dB)")
            per_mode = []
            for mode in common.LIT_MODES:
                m = cheapest(grp, thr, modes=(mode,))
                per_mode.append(f"{mode} {m['mesh']} {m['seconds'] * 1e3:.1f} ms" if m else f"{mode} never")
            text += "; per mode: " + ", ".join(per_mode)
            if strict is None:
                text += f"; counting silhouette pixels too, no configuration reaches {thr:.0f} dB"
            else:
                text += (f"; counting silhouette pixels too: {strict['mode']} on {strict['mesh']} "
                         f"({strict['seconds'] * 1e3:.1f} ms, {strict['union_psnr']:.1f} dB)")
            lines.append(text)
        front = pareto(grp)
        lines.append("- Pareto front (time, SPEC PSNR): " + " → ".join(
            f"{r['mode']} {r['mesh']} ({r['seconds'] * 1e3:.1f} ms, {fmt(r['psnr'], 1)} dB)" for r in front))
        out += [line + "\n" for line in lines]
    return "".join(out)


def mode_summary(rows):
    """Markdown: per mode, at matched meshes, the ratio of its error to Phong's and of its time."""
    out = []
    for (surface, w, h), grp in groups(rows).items():
        by = {(r["mesh"], r["mode"]): r for r in grp}
        meshes_ = sorted({r["mesh"] for r in grp}, key=lambda m: by[(m, "phong")]["triangles"])
        ratios = {mode: [] for mode in ("flat", "gouraud")}
        hl = {mode: [] for mode in common.LIT_MODES}
        mach = {mode: [] for mode in common.LIT_MODES}
        for m in meshes_:
            ph = by[(m, "phong")]
            for mode in ratios:
                if ph["mae"] > 0:
                    ratios[mode].append(by[(m, mode)]["mae"] / ph["mae"])
            for mode in common.LIT_MODES:
                hl[mode].append(by[(m, mode)]["hl_mae"])
                mach[mode].append(by[(m, mode)]["mach"])
        out.append(f"- {surface} {w}x{h}: MAE relative to Phong at the same mesh (median over the sweep): "
                   + ", ".join(f"{mode} {np.median(v):.1f}x" for mode, v in ratios.items() if v)
                   + "; highlight MAE (median over the sweep): "
                   + ", ".join(f"{mode} {np.nanmedian(v):.2f}" for mode, v in hl.items())
                   + "; Mach-band measure (median): "
                   + ", ".join(f"{mode} {np.nanmedian(v):.3f}" for mode, v in mach.items()) + "\n")
    return "".join(out)


def table(rows, width, height):
    """Markdown table of every row at one size."""
    header = ["surface", "mesh", "triangles", "mode", "time ms (median)", "min ms", "MAE", "max", "PSNR dB",
              "only img / only ref px", "PSNR incl. silhouette", "highlight MAE", "highlight max",
              "Mach band"]
    body = []
    for r in rows:
        if (r["width"], r["height"]) != (width, height):
            continue
        body.append([r["surface"], r["mesh"], fmt(r["triangles"]), r["mode"], fmt_ms(r["seconds"], 2),
                     fmt_ms(r["seconds_min"], 2),
                     fmt(r["mae"], 3), fmt(r["max_abs"], 0), fmt(r["psnr"], 1),
                     f"{r['only_image']} / {r['only_reference']}", fmt(r["union_psnr"], 1),
                     fmt(r["hl_mae"], 2), fmt(r["hl_max"], 0), fmt(r["mach"], 3)])
    return markdown_table(header, body)


def csv_rows(rows):
    header = ["surface", "family", "mesh", "triangles", "width", "height", "mode", "seconds_median",
              "seconds_min", "mae", "max_abs", "psnr", "covered_both", "only_image", "only_reference", "union_psnr",
              "hl_mae", "hl_max", "hl_psnr", "mach"]
    body = [[r["surface"], r["family"], r["mesh"], r["triangles"], r["width"], r["height"], r["mode"],
             r["seconds"], r["seconds_min"], r["mae"], r["max_abs"], r["psnr"], r["covered_both"], r["only_image"],
             r["only_reference"], r["union_psnr"], r["hl_mae"], r["hl_max"], r["hl_psnr"], r["mach"]]
            for r in rows]
    return header, body
