"""The errors polyshade raises for user-facing failures.

Every failure a user can cause (a bad option, an unreadable file, an unwritable output) raises a
subclass of :class:`PolyshadeError` whose message is one line naming the file or option and the
problem. The CLI turns them into that line on stderr and the exit code below; nothing else is
caught there, so any other exception is a bug.

Exit codes (the one place they are defined):

    0  success
    1  a file could not be read, parsed, rendered or written (MeshError, SceneFileError, OutputError,
       ImageFileError)
    2  a bad option or scene value (SceneError), or a usage error caught by click itself
"""


class PolyshadeError(Exception):
    """Base class of every user-facing failure. ``exit_code`` is what the CLI exits with."""

    exit_code = 1


class SceneError(PolyshadeError, ValueError):
    """An invalid scene value or option: negative shininess, zero-size image, eye == target, ..."""

    exit_code = 2


class SceneFileError(PolyshadeError):
    """A scene file that cannot be read or parsed (missing, not JSON/TOML, wrong top-level type)."""


class MeshError(PolyshadeError):
    """A mesh file that cannot be read or used: missing, unknown format, malformed, empty, NaN."""


class OutputError(PolyshadeError):
    """An output that cannot be written: unknown extension, unwritable folder, ..."""


class ImageFileError(PolyshadeError):
    """An image that cannot be read or compared (missing, unknown format, unreadable, other size)."""
