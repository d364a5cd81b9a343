"""PNG plots of the results (matplotlib, the `bench` extra). Small files: low dpi, few pixels."""
import math

import numpy as np

from . import common
from .common import short_count

DPI = 72
COLORS = {"none": "#888888", "flat": "#d95f02", "gouraud": "#1b9e77", "phong": "#7570b3"}
MARKERS = {"none": "x", "flat": "s", "gouraud": "^", "phong": "o"}
STAGE_COLORS = ["#a6cee3", "#1f78b4", "#b2df8a", "#33a02c", "#fb9a99", "#e31a1c", "#fdbf6f", "#ff7f00",
                "#cab2d6", "#6a3d9a"]


def available():
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 8, "axes.titlesize": 9, "legend.fontsize": 7})
    return plt


def _plain_log_ticks(ax, x=True, y=True):
    """Tick labels as plain numbers (0.5, 2, 100) instead of 5x10^-1 on log axes."""
    from matplotlib.ticker import FuncFormatter, NullFormatter

    f = FuncFormatter(lambda v, _: f"{v:g}")
    for use, axis in ((x, ax.xaxis), (y, ax.yaxis)):
        if use and axis.get_scale() == "log":
            axis.set_major_formatter(f)
            axis.set_minor_formatter(NullFormatter())


def _save(fig, path):
    for ax in fig.axes:
        _plain_log_ticks(ax)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def _panels(rows):
    keys = []
    for r in rows:
        k = (r["surface"], r["family"])
        if k not in keys:
            keys.append(k)
    return keys


def time_vs_error(rows, size, path):
    plt = _plt()
    sel = [r for r in rows if (r["width"], r["height"]) == size]
    panels = _panels(sel)
    fig, axes = plt.subplots(2, len(panels), figsize=(3.6 * len(panels), 6.4), squeeze=False)
    for col, (surface, family) in enumerate(panels):
        for row_i, (key, ylabel, logy) in enumerate((("mae", "MAE (8-bit units)", True), ("psnr", "PSNR (dB)", False))):
            ax = axes[row_i][col]
            for mode in common.MODES:
                pts = sorted((r for r in sel if r["surface"] == surface and r["family"] == family and r["mode"] == mode),
                             key=lambda r: r["triangles"])
                pts = [r for r in pts if math.isfinite(r[key]) and (r[key] > 0 or not logy)]
                if not pts:
                    continue
                x = [r["seconds"] * 1e3 for r in pts]
                y = [r[key] for r in pts]
                label = mode if mode != "none" else "none (vs unlit ray-cast)"
                ax.plot(x, y, marker=MARKERS[mode], color=COLORS[mode], ms=4, lw=1,
                        ls="--" if mode == "none" else "-", label=label)
                if mode != "none":
                    for xi, yi, r in zip(x, y, pts):
                        ax.annotate(short_count(r["triangles"]), (xi, yi), fontsize=5.5, color=COLORS[mode],
                                    xytext=(2, 2), textcoords="offset points")
            _style_panel(ax, "median frame time (ms)", ylabel, logy,
                         f"{surface} ({family}) {size[0]}x{size[1]}" if row_i == 0 else None,
                         legend=col == 0 and row_i == 0)
    fig.suptitle("Error against frame time (labels: triangle count)", fontsize=10)
    return _save(fig, path)


def _style_panel(ax, xlabel, ylabel, logy, title, legend):
    """One panel of the per-surface grids: log x (and y), grid, labels, title on the top row,
    legend in the first panel."""
    ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.25)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if legend:
        ax.legend(loc="best")


def highlight_mach(rows, size, path):
    plt = _plt()
    sel = [r for r in rows if (r["width"], r["height"]) == size]
    panels = _panels(sel)
    fig, axes = plt.subplots(2, len(panels), figsize=(3.4 * len(panels), 5.6), squeeze=False)
    for col, (surface, family) in enumerate(panels):
        for row_i, (key, ylabel) in enumerate((("hl_mae", "highlight-region MAE"), ("mach", "Mach-band measure"))):
            ax = axes[row_i][col]
            for mode in common.LIT_MODES:
                pts = sorted((r for r in sel if r["surface"] == surface and r["family"] == family and r["mode"] == mode),
                             key=lambda r: r["triangles"])
                pts = [r for r in pts if math.isfinite(r[key]) and r[key] > 0]
                if pts:
                    ax.plot([r["triangles"] for r in pts], [r[key] for r in pts], marker=MARKERS[mode],
                            color=COLORS[mode], ms=4, lw=1, label=mode)
            _style_panel(ax, "triangles", ylabel, True,
                         f"{surface} ({family}) {size[0]}x{size[1]}" if row_i == 0 else None,
                         legend=col == 0 and row_i == 0)
    return _save(fig, path)


def heatmaps(maps, path, vmax=16.0, title="|render - ray-cast|, max over R, G, B (8-bit units)"):
    plt = _plt()
    import matplotlib

    items = list(maps.items())
    if not items:
        return None
    ncol = min(4, len(items))
    nrow = math.ceil(len(items) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(2.7 * ncol, 2.9 * nrow), squeeze=False)
    cmap = matplotlib.colormaps["magma"].copy()
    cmap.set_bad("#f0f0f0")
    im = None
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (key, m) in zip(axes.ravel(), items):
        shown = np.where(m < 0, np.nan, m)
        im = ax.imshow(np.clip(shown, 0, vmax), cmap=cmap, vmin=0, vmax=vmax, interpolation="nearest")
        mism = np.zeros(m.shape + (4,))
        mism[m < 0] = (0.0, 0.9, 0.9, 1.0)
        ax.imshow(mism, interpolation="nearest")
        label = key if isinstance(key, str) else " ".join(str(k) if not isinstance(k, tuple) else f"{k[0]}x{k[1]}"
                                                          for k in key)
        ax.set_title(label, fontsize=7)
    if im is not None:
        fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.7, label=f"clipped at {vmax:g}; cyan: covered in one only")
    fig.suptitle(title, fontsize=9)
    return _save(fig, path)


def _stage_bars(ax, sel, xlabels, stages):
    from .scaling import EXTRA_STAGES

    bottom = np.zeros(len(sel))
    for i, s in enumerate(stages):
        v = np.array([r["stages"].get(s, 0.0) * 1e3 for r in sel])
        extra = s in EXTRA_STAGES
        ax.bar(range(len(sel)), v, bottom=bottom, color=STAGE_COLORS[i % len(STAGE_COLORS)],
               label=s + (" (after the frame)" if extra else ""), hatch="///" if extra else None,
               alpha=0.6 if extra else 1.0)
        bottom += v
    ax.set_xticks(range(len(sel)))
    ax.set_xticklabels(xlabels, rotation=45, ha="right", fontsize=6)
    ax.set_ylabel("ms (median per stage)")


def scaling(rows, path_prefix):
    """scaling_triangles.png, scaling_resolution.png, scaling_overdraw.png."""
    from .scaling import stage_names

    plt = _plt()
    paths = []
    for kind, xkey, xlabel in (("triangles", "triangles", "triangles"),
                               ("resolution", "pixels", "pixels in the frame"),
                               ("overdraw", "layers", "layers (overdraw)")):
        sel_all = [r for r in rows if r["kind"] == kind]
        if not sel_all:
            continue
        modes = [m for m in common.MODES if any(r["mode"] == m for r in sel_all)]
        fig, axes = plt.subplots(1, 1 + len(modes), figsize=(3.3 * (1 + len(modes)), 3.4), squeeze=False)
        ax = axes[0][0]
        for mode in modes:
            for order, ls in (("back_to_front", "-"), ("front_to_back", ":")) if kind == "overdraw" else ((None, "-"),):
                pts = sorted((r for r in sel_all if r["mode"] == mode and (order is None or r.get("order") == order)),
                             key=lambda r: r[xkey])
                if pts:
                    lab = mode if order is None else f"{mode} {order.replace('_', ' ')}"
                    ax.plot([r[xkey] for r in pts], [r["seconds"] * 1e3 for r in pts], marker=MARKERS[mode],
                            color=COLORS[mode], ms=4, lw=1, ls=ls, label=lab)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.25)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("median frame time (ms)")
        ax.set_title(f"frame time vs {kind}")
        ax.legend(fontsize=6)
        stages = stage_names(sel_all)
        for i, mode in enumerate(modes):
            sel = sorted((r for r in sel_all if r["mode"] == mode and r.get("order") in (None, "back_to_front")),
                         key=lambda r: r[xkey])
            labels = [short_count(r["triangles"]) if kind == "triangles" else
                      (f"{r['width']}x{r['height']}" if kind == "resolution" else str(r["layers"])) for r in sel]
            _stage_bars(axes[0][i + 1], sel, labels, stages)
            axes[0][i + 1].set_title(f"{mode}: stages" + (" (back to front)" if kind == "overdraw" else ""))
            if i == len(modes) - 1:
                axes[0][i + 1].legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0))
        paths.append(_save(fig, path_prefix.parent / f"{path_prefix.name}_{kind}.png"))
    return paths


def threads(rows, path):
    plt = _plt()
    by = {}
    for r in rows:
        by.setdefault((r["label"], r["mode"]), {})[r["threads"]] = r
    keys = [k for k, d in by.items() if 1 in d and 2 in d]
    if not keys:
        return None
    fig, ax = plt.subplots(figsize=(max(7.0, 0.75 * len(keys)), 3.6))
    x = np.arange(len(keys))
    ax.bar(x - 0.2, [by[k][1]["seconds"] * 1e3 for k in keys], 0.4, label="1 thread", color="#bbbbbb")
    ax.bar(x + 0.2, [by[k][2]["seconds"] * 1e3 for k in keys], 0.4, label="2 threads", color="#1f78b4")
    for xi, k in zip(x, keys):
        ax.annotate(f"x{by[k][1]['seconds'] / by[k][2]['seconds']:.2f}", (xi + 0.2, by[k][2]["seconds"] * 1e3),
                    fontsize=6, ha="center", xytext=(0, 2), textcoords="offset points")
    ax.set_xticks(x)
    ax.set_xticklabels([f"{lab.replace(' (', chr(10) + '(')}\n{mode}" for lab, mode in keys], rotation=60, ha="right",
                       fontsize=5.5)
    ax.set_ylabel("median frame time (ms)")
    ax.set_title("threads (interleaved; label: speed-up)")
    ax.legend()
    return _save(fig, path)


def peers(rows, path):
    plt = _plt()
    if not rows:
        return None
    fig, ax = plt.subplots(figsize=(max(6, 0.55 * len(rows)), 3.4))
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [r["polyshade_s"] * 1e3 for r in rows], 0.4, label="polyshade", color="#7570b3")
    ax.bar(x + 0.2, [r["llvmpipe_s"] * 1e3 for r in rows], 0.4, label="llvmpipe", color="#e6ab02")
    for xi, r in zip(x, rows):
        ax.annotate(f"{r['ratio']:.2f}", (xi - 0.2, r["polyshade_s"] * 1e3), fontsize=6, ha="center",
                    xytext=(0, 2), textcoords="offset points")
    ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xticklabels([f"{r['label']} {r['mode']}\n{r['threads']}t" for r in rows], rotation=45, ha="right", fontsize=6)
    ax.set_ylabel("median frame time (ms)")
    ax.set_title("polyshade vs llvmpipe, same run, interleaved (label: ratio polyshade / llvmpipe)")
    ax.legend()
    return _save(fig, path)
