"""PNG encoding: 8- and 16-bit grey, RGB and RGBA, with zlib and numpy only.

Why not imageio here, when imageio writes every other format: its Pillow plugin calls
``PIL.Image.registered_extensions()``, which imports every Pillow format plugin (AVIF, DDS, ...)
before it writes one PNG. That costs 0.15 s a process here, a quarter of the whole warm-cache budget
for rendering a 70k-face mesh to a PNG (issue 8), for a format that is a few chunks around one zlib
stream. The images are the same pixels; tests read them back through imageio.

Every row is stored with PNG filter type 2 ("Up": the byte minus the byte above it), which costs one
vectorised subtraction and turns the vertical coherence of rendered images (flat backgrounds, smooth
shading) into runs of zeros. By default those are compressed with zlib's run-length strategy
(Z_RLE) rather than its general LZ77 search at level 6: measured on the bunny's 1920x1080 render,
the whole encode took 17 ms instead of 53 ms, for a file of 236 KB instead of 190 KB (+24%; a
240x240 sphere: 10.8 KB instead of 7.7 KB). 36 ms is 6% of the warm-cache budget for rendering a
70k-face mesh to a PNG (issue 8); a caller who wants the smaller file passes a compression level.

The filtered bytes are compressed in pieces of PIECE_BYTES, each a raw deflate stream of its own
that ends on a byte boundary (a sync flush; the last one finishes), on the current threads
(polyshade.workers; zlib releases the GIL), and joined behind one zlib header, with the Adler-32 of
the whole combined from the pieces' (zlib's adler32_combine). pigz writes its streams the same way.
A piece starts without its predecessor's history, which the run-length strategy barely uses (the
bunny's file: 236,091 bytes in one piece, 234,369 in five). The pieces depend on the image's size
only, so the bytes do not depend on the thread count. The bunny's 1920x1080 encode, median of 20:
17.5 ms on one thread, 12.4 ms on two.
"""

import functools
import struct
import zlib

import numpy as np

SIGNATURE = b"\x89PNG\r\n\x1a\n"
COLOR_TYPES = {1: 0, 2: 4, 3: 2, 4: 6}  # channels -> PNG colour type (grey, grey+alpha, RGB, RGBA)
FILTER_UP = 2
RUN_LENGTH = None  # compression_level meaning "zlib's Z_RLE strategy"


def _chunk(kind: bytes, payload: bytes) -> bytes:
    return (struct.pack(">I", len(payload)) + kind + payload
            + struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF))


def encode_png(image: np.ndarray, compression_level: int | None = RUN_LENGTH) -> bytes:
    """The PNG file bytes of `image`: (H, W) or (H, W, C) with C in 1..4, uint8 or uint16.

    Row 0 is the top of the picture, as in every polyshade image. uint16 samples are written
    big-endian, as PNG requires. compression_level None (the default) compresses with zlib's
    run-length strategy (fast, see the module docstring); 0 (none) to 9 (smallest, slowest) use
    zlib's default strategy at that level.
    Raises ValueError for any other shape or dtype.
    """
    image = np.asarray(image)
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"PNG needs uint8 or uint16 samples, not {image.dtype}")
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3 or image.shape[2] not in COLOR_TYPES or image.shape[0] < 1 or image.shape[1] < 1:
        raise ValueError(f"PNG needs an (H, W) or (H, W, 1-4) image, not shape {image.shape}")
    height, width, channels = image.shape
    rows = np.ascontiguousarray(image, dtype=image.dtype.newbyteorder(">")).view(np.uint8)
    rows = rows.reshape(height, width * channels * image.dtype.itemsize)
    filtered = np.empty((height, rows.shape[1] + 1), dtype=np.uint8)
    filtered[:, 0] = FILTER_UP
    filtered[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=filtered[1:, 1:])  # uint8 arithmetic wraps mod 256, as PNG's
    header = struct.pack(">IIBBBBB", width, height, 8 * image.dtype.itemsize, COLOR_TYPES[channels], 0, 0, 0)
    return (SIGNATURE + _chunk(b"IHDR", header)
            + _chunk(b"IDAT", _deflate(filtered, compression_level))
            + _chunk(b"IEND", b""))


# Bytes of filtered image data a piece (the last piece takes the remainder; an image of less
# is one piece, compressed on the calling thread).
PIECE_BYTES = 1 << 20
_ADLER_BASE = 65521


def _deflate(data: np.ndarray, compression_level: int | None) -> bytes:
    """The zlib stream of `data` (C-contiguous uint8), compressed in pieces (module docstring)."""
    from .workers import run_parts

    options = _compressor_options(compression_level, -zlib.MAX_WBITS)  # raw deflate: no header, no trailer
    flat = data.reshape(-1)
    n_pieces = max(1, flat.size // PIECE_BYTES)
    bounds = [p * flat.size // n_pieces for p in range(n_pieces + 1)]
    streams, adlers = [b""] * n_pieces, [1] * n_pieces

    def compress_piece(piece, _n_parts):
        chunk = flat[bounds[piece]:bounds[piece + 1]]
        compressor = zlib.compressobj(*options)
        last = piece == n_pieces - 1
        streams[piece] = compressor.compress(chunk) + compressor.flush(zlib.Z_FINISH if last else zlib.Z_SYNC_FLUSH)
        adlers[piece] = zlib.adler32(chunk)

    run_parts(compress_piece, n_pieces)
    adler = adlers[0]
    for piece in range(1, n_pieces):
        adler = adler32_combine(adler, adlers[piece], bounds[piece + 1] - bounds[piece])
    return _zlib_header(compression_level) + b"".join(streams) + struct.pack(">I", adler)


def _compressor_options(compression_level: int | None, window_bits: int) -> tuple:
    """zlib.compressobj's arguments for encode_png's compression_level."""
    if compression_level is RUN_LENGTH:
        return (6, zlib.DEFLATED, window_bits, 9, zlib.Z_RLE)
    return (compression_level, zlib.DEFLATED, window_bits)


@functools.lru_cache(maxsize=None)
def _zlib_header(compression_level: int | None) -> bytes:
    """The two header bytes zlib writes for these options (the level is a hint in them)."""
    return zlib.compressobj(*_compressor_options(compression_level, zlib.MAX_WBITS)).flush()[:2]


def adler32_combine(adler1: int, adler2: int, length2: int) -> int:
    """The Adler-32 of A + B from A's (adler1), B's (adler2) and B's length: zlib's adler32_combine."""
    rem = length2 % _ADLER_BASE
    sum1 = adler1 & 0xFFFF
    sum2 = (rem * sum1) % _ADLER_BASE
    sum1 += (adler2 & 0xFFFF) + _ADLER_BASE - 1
    sum2 += (adler1 >> 16) + (adler2 >> 16) + _ADLER_BASE - rem
    sum1 %= _ADLER_BASE
    sum2 %= _ADLER_BASE
    return sum1 | (sum2 << 16)
