"""The command line: each command parses its options, calls the public API and reports.

One module per command (render.py, ...); _common.py holds the error reporting they share. Exit codes
are documented in polyshade.errors. Heavy modules are imported inside the commands so that
`polyshade --help` is instant.
"""
import gc

import click

from .. import __version__
from ._common import OneLineGroup


@click.group(cls=OneLineGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", "-V", prog_name="polyshade")
def main():
    """Render polygon meshes on the CPU with the classic shading methods.

    \b
    Modes: none (unlit), flat (one colour per face), gouraud (intensities
    at the vertices, interpolated), phong (normals interpolated, lit per pixel).
    The rendering contract (camera, fill rule, lighting, defaults) is SPEC.md.

    \b
    Examples:
      polyshade render model.obj --mode phong -o model.png
      polyshade render --scene scene.json -o out.png
      polyshade render -o sphere.png            (the bundled icosphere)
      polyshade compare model.obj -o grid.png   (none, flat, gouraud, phong side by side)
      polyshade turntable model.obj -o spin.gif
      polyshade info model.obj
      polyshade diff golden.png new.png --max-error 0.5
      polyshade batch meshes/ --out thumbs --size 256x192
      polyshade explore                         (the demos, in the browser)
    """


# Each command lives in its own module; add a new one here.
from .batch import batch  # noqa: E402
from .compare import compare  # noqa: E402
from .diff import diff  # noqa: E402
from .explore import explore  # noqa: E402
from .info import info  # noqa: E402
from .render import render  # noqa: E402
from .turntable import turntable  # noqa: E402

for _command in (render, compare, turntable, info, diff, batch):
    main.add_command(_command)
main.add_command(explore)


def run():
    """The ``polyshade`` console script and ``python -m polyshade``: main(), then gc.freeze().

    At exit the interpreter's final garbage collections walk every object still alive, and Numba
    leaves hundreds of thousands (its type system, registries, compiled-function records): about
    0.1 s of a warm 0.6 s render, measured. Frozen objects are not walked; they are freed with the
    process all the same, and atexit handlers still run. Only here, not in main(): a caller that
    invokes main() in-process (click's CliRunner, a script) keeps its collector as it was.
    """
    try:
        main()
    finally:
        gc.freeze()
