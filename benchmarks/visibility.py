"""Where the visibility pass pays: the edge walker with and without it, side by side.

    python -m benchmarks.visibility [--threads 2] [--repeats 9] [--size 1920x1080]

The visibility pass (rasterize's `visibility_pass`) walks the draw list twice: depth and triangle id
first, then the channels of the visible fragments only. Without it the channels of every fragment
that passes the depth test are written, and overwritten by every nearer one. The pipeline switches
it on when its estimate of the depth complexity (the drawn faces' summed screen area over their
bounding box's, from the classifier) exceeds pipeline.VISIBILITY_PASS_DEPTH_COMPLEXITY, unless the
faces get farther along the draw order (then the depth test already rejects what is hidden).

Scenes: N layers drawn back to front (every layer overwrites: the worst case for writing the
channels forward) and front to back (the depth test rejects every later layer: the best case), and
icospheres (overdraw about 1). Each scene is rendered by render_frame into the 8-bit framebuffer
with the pass forced off and forced on (pipeline.VISIBILITY_PASS), interleaved (off on off on ...); the images are checked
identical. Reported: median frame and raster-stage times, their ratio, the estimate and the
measured overdraw. Writes benchmarks/results/visibility.md.
"""
import argparse
import time
from pathlib import Path

import numpy as np

from . import common
from .common import markdown_table, provenance_markdown

RESULT = Path(__file__).resolve().parent / "results" / "visibility.md"


def scenes(width, height):
    from polyshade import primitives

    from .scaling import layers

    out = []
    for n in (1, 2, 4, 8, 16):
        out.append((f"{n} layers, back to front", common.prepare_mesh(*layers(n, width, height))))
    for n in (4, 16):
        out.append((f"{n} layers, front to back",
                    common.prepare_mesh(*layers(n, width, height, order="front_to_back"))))
    for level in (5, 7):
        out.append((f"ico{level}", common.prepare_mesh(*primitives.icosphere(level))))
    return out


def measure(mesh, scene, threads, repeats):
    """{False: (frame s, raster s), True: ...} medians, the last frame's stats, and whether the images match."""
    from polyshade import pipeline

    saved = pipeline.VISIBILITY_PASS
    frames = {False: [], True: []}
    images = {}
    stats = None
    try:
        for i in range(repeats + 1):
            for forced in (False, True):
                pipeline.VISIBILITY_PASS = "always" if forced else "never"
                t0 = time.perf_counter()
                frame = pipeline.render_frame(mesh, scene, threads=threads, output="uint8")
                wall = time.perf_counter() - t0
                assert frame.stats["visibility_pass"] == forced
                if i:  # the first round warms up
                    frames[forced].append((wall, frame.stats["seconds"]["raster"]))
                images[forced] = frame.image
                stats = frame.stats
    finally:
        pipeline.VISIBILITY_PASS = saved
    medians = {k: (common.median([w for w, _ in v]), common.median([r for _, r in v])) for k, v in frames.items()}
    return medians, stats, bool(np.array_equal(images[False], images[True]))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=common.DEFAULT_THREADS)
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--size", default="1920x1080")
    parser.add_argument("--out", type=Path, default=RESULT)
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    common.set_command("python -m benchmarks.visibility " + " ".join(argv if argv is not None else []))
    common.warm_up_kernels(args.threads)
    from polyshade import pipeline

    rows = []
    for label, mesh in scenes(width, height):
        for mode in ("gouraud", "phong"):
            scene = common.make_scene(mode, width, height)
            medians, stats, same = measure(mesh, scene, args.threads, args.repeats)
            (off, off_raster), (on, on_raster) = medians[False], medians[True]
            chosen = pipeline.render_frame(mesh, scene, threads=args.threads, output="uint8").stats["visibility_pass"]
            rows.append([label, mode, f"{stats['depth_complexity_estimate']:.2f}", f"{stats['overdraw']:.2f}",
                         f"{off * 1e3:.1f}", f"{on * 1e3:.1f}", f"**{on / off:.2f}**",
                         f"{off_raster * 1e3:.1f}", f"{on_raster * 1e3:.1f}", "on" if chosen else "off",
                         "yes" if same else "NO"])
            common.log(" | ".join(rows[-1]))
    header = ["scene", "mode", "estimated depth complexity", "measured overdraw", "frame ms, pass off",
              "frame ms, pass on", "on / off", "raster ms, off", "raster ms, on", "pipeline chooses",
              "images identical"]
    text = ["# The visibility pass: where it pays", "", provenance_markdown(
        {"threads": args.threads, "size": f"{width}x{height}", "repeats": args.repeats,
         "threshold (VISIBILITY_PASS_DEPTH_COMPLEXITY)": pipeline.VISIBILITY_PASS_DEPTH_COMPLEXITY}), "",
        __doc__.split("\n\n", 2)[2].strip(), "", markdown_table(header, rows), ""]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(text))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
