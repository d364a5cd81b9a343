"""`polyshade diff`: SPEC.md's error figures between two images; a gate for CI."""
import click

from ._common import fail_cleanly, report


@click.command()
@click.argument("image_a", metavar="A")
@click.argument("image_b", metavar="B")
@click.option("--heat", metavar="OUT.png", help="Write a heat map of the per-pixel error (black 0 .. white = the largest).")
@click.option("--max-error", type=click.FloatRange(min=0), metavar="X",
              help="Fail (exit 1) when the mean absolute error (8-bit units) exceeds X.")
@click.option("--max-abs", type=click.FloatRange(min=0), metavar="X",
              help="Fail (exit 1) when the largest absolute error of any value exceeds X.")
@click.option("--min-psnr", type=float, metavar="DB", help="Fail (exit 1) when the PSNR is below DB.")
@click.option("--max-coverage-diff", type=click.IntRange(min=0), metavar="N",
              help="Fail (exit 1) when more than N pixels are covered in only one image.")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON instead of one line.")
@fail_cleanly
def diff(image_a, image_b, heat, max_error, max_abs, min_psnr, max_coverage_diff, as_json):
    """Compare image B with the reference A: SPEC.md's error figures.

    Prints, over the pixels covered in both: the mean and max absolute error
    of the R, G, B values in 8-bit units and the PSNR in dB, and the pixels
    covered in only one image. Coverage is the alpha channel (alpha > 0) where
    an image has one; without alpha every pixel counts as covered. A and B are
    .png .jpg .bmp .tif or .npy (float intensities; a 4th channel is coverage).

    \b
    Exit codes: 0 within every threshold given; 1 over one (the reason on
    stderr), or a file that cannot be read or written; 2 a bad option.

    \b
    Examples:
      polyshade diff golden.png new.png
      polyshade diff golden.png new.png --max-error 0.5 --max-abs 1   (CI gate)
      polyshade diff a.png b.png --heat where.png --json
    """
    import json
    import math
    import sys

    from .. import image
    from ..diff import diff_files

    if heat is not None:
        image.check_writable(heat)
    error, heat_map, scale = diff_files(image_a, image_b)
    if heat is not None:
        image.write_image(heat, heat_map)
    figures = {"mae": error.mae, "max_abs": error.max_abs, "psnr": error.psnr, "covered_both": error.covered_both,
               "only_a": error.only_reference, "only_b": error.only_image}
    if as_json:
        click.echo(json.dumps({k: (None if isinstance(v, float) and math.isnan(v) else
                                   ("inf" if v == math.inf else v)) for k, v in figures.items()}))
    else:
        click.echo(f"MAE {error.mae:.3f}  max {error.max_abs:.0f}  PSNR {error.psnr:.2f} dB  "
                   f"covered {error.covered_both}  only A {error.only_reference}  only B {error.only_image}")
    failures = []
    nothing = error.covered_both == 0
    if max_error is not None and (nothing or error.mae > max_error):
        failures.append(f"MAE {error.mae:.3f} > {max_error:g}")
    if max_abs is not None and (nothing or error.max_abs > max_abs):
        failures.append(f"max {error.max_abs:.0f} > {max_abs:g}")
    if min_psnr is not None and (nothing or error.psnr < min_psnr):
        failures.append(f"PSNR {error.psnr:.2f} dB < {min_psnr:g} dB")
    coverage_diff = error.only_image + error.only_reference
    if max_coverage_diff is not None and coverage_diff > max_coverage_diff:
        failures.append(f"{coverage_diff} pixels covered in one image only > {max_coverage_diff}")
    if failures:
        why = "no pixel is covered in both images" if nothing else "; ".join(failures)
        report(f"polyshade: over threshold: {why}")
        sys.exit(1)
