"""Writing files whole or not at all: a temporary file beside the target, then os.replace.

`polyshade.image.write_image` does this for one image; this module does it for bytes already
encoded (several outputs of one render, written only once all of them encoded) and for writers that
need a path of their own (imageio's ffmpeg plugin writes .mp4 to a file, not to bytes).
"""
import contextlib
import os
import tempfile

from .errors import OutputError


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path, suffix=".tmp"):
    """Yield a temporary path in `path`'s folder; on success it replaces `path`, on any error it is removed.

    An OSError while writing or replacing becomes an OutputError naming `path`.
    """
    path = str(path)
    folder = os.path.dirname(os.path.abspath(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=".polyshade-", suffix=suffix, dir=folder)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {exc.strerror}") from None
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files; give the output the usual mode
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {exc.strerror}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_bytes(path, data):
    """Write `data` (bytes) to `path` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as stream:
            stream.write(data)


def write_all(outputs):
    """Write every (path, bytes) pair; the bytes are all encoded before the first file is touched.

    Each file is atomic. If a later one fails, the ones already written by this call are removed
    again (a previous file at their path is lost in that rare case: it was replaced).
    """
    written = []
    try:
        for path, data in outputs:
            write_bytes(path, data)
            written.append(path)
    except OutputError:
        for path in written:
            with contextlib.suppress(OSError):
                os.unlink(path)
        raise
