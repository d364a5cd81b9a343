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
    """The ``polyshade`` console script and ``python -m polyshade``: main() without the cyclic
    garbage collector, then gc.freeze().

    Start-up allocates hundreds of thousands of objects that live as long as the process (Numba's
    type system, registries, compiled-function records), and the collector walks them again and
    again while they are made: about 140 collections, one of them a full one, 40 ms of a warm 0.6 s
    render of a 70k-face mesh (measured with gc.callbacks). A one-shot command makes next to no
    cyclic garbage (its frames are numpy arrays, freed by reference counting), so the collector stays
    off; commands that go on working (batch, explore, turntable) turn it back on with the start-up
    objects frozen (_common.resume_garbage_collection).

    At exit the interpreter's final collections walk every object still alive: about 0.1 s, measured.
    Frozen objects are not walked; they are freed with the process all the same, and atexit handlers
    still run. Only here, not in main(): a caller that invokes main() in-process (click's CliRunner,
    a script) keeps its collector as it was.
    """
    gc.disable()
    try:
        main()
    finally:
        gc.freeze()
