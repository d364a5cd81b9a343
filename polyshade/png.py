"""PNG encoding: 8- and 16-bit grey, RGB and RGBA, with zlib and numpy only.

Why not imageio here, when imageio writes every other format: its Pillow plugin calls
``PIL.Image.registered_extensions()``, which imports every Pillow format plugin (AVIF, DDS, ...)
before it writes one PNG. That costs 0.15 s a process here, a quarter of the whole warm-cache budget
for rendering a 70k-face mesh to a PNG (issue 8), for a format that is a few chunks around one zlib
stream. The images are the same pixels; tests read them back through imageio.

Every row is stored with PNG filter type 2 ("Up": the byte minus the byte above it), which costs one
vectorised subtraction and, on rendered images (flat backgrounds, smooth shading), compresses about
as well as Pillow's default output at zlib level 6.
"""

import struct
import zlib

import numpy as np

SIGNATURE = b"\x89PNG\r\n\x1a\n"
COLOR_TYPES = {1: 0, 2: 4, 3: 2, 4: 6}  # channels -> PNG colour type (grey, grey+alpha, RGB, RGBA)
FILTER_UP = 2
COMPRESSION_LEVEL = 6


def _chunk(kind: bytes, payload: bytes) -> bytes:
    return (struct.pack(">I", len(payload)) + kind + payload
            + struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF))


def encode_png(image: np.ndarray, compression_level: int = COMPRESSION_LEVEL) -> bytes:
    """The PNG file bytes of `image`: (H, W) or (H, W, C) with C in 1..4, uint8 or uint16.

    Row 0 is the top of the picture, as in every polyshade image. uint16 samples are written
    big-endian, as PNG requires. compression_level is zlib's, 0 (none) to 9 (smallest, slowest).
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
            + _chunk(b"IDAT", zlib.compress(filtered.tobytes(), compression_level))
            + _chunk(b"IEND", b""))
