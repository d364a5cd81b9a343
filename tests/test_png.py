"""polyshade.png: the PNG encoder, checked by decoding its files with Pillow (through imageio)."""
import io
import subprocess
import sys
import zlib

import imageio.v3 as iio
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from polyshade.png import encode_png


def _decode(data):
    return iio.imread(io.BytesIO(data), extension=".png")


@settings(max_examples=60, deadline=None)
@given(
    image=st.sampled_from([np.uint8, np.uint16]).flatmap(
        lambda dtype: hnp.arrays(
            dtype,
            st.tuples(st.integers(1, 9), st.integers(1, 9), st.sampled_from([0, 1, 2, 3, 4])).map(
                lambda s: s[:2] if s[2] == 0 else s),
        )
    )
)
def test_round_trip_every_layout(image):
    data = encode_png(image)
    expected = image[:, :, 0] if image.ndim == 3 and image.shape[2] == 1 else image
    np.testing.assert_array_equal(_plain_decode(data).reshape(expected.shape), expected)
    if image.dtype == np.uint8 or expected.ndim == 2:  # Pillow reduces 16-bit colour to 8 bits
        decoded = _decode(data)
        assert decoded.dtype == image.dtype
        np.testing.assert_array_equal(decoded.reshape(expected.shape), expected)


def _plain_decode(data):
    """A second, minimal decoder for what Pillow cannot read back (16-bit colour): IHDR + one IDAT."""
    width, height, depth, color = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big"), data[24], data[25]
    channels = {0: 1, 4: 2, 2: 3, 6: 4}[color]
    length = int.from_bytes(data[33:37], "big")
    assert data[37:41] == b"IDAT"
    raw = np.frombuffer(zlib.decompress(data[41:41 + length]), dtype=np.uint8).reshape(height, -1)
    assert np.all(raw[:, 0] == 2)  # every row filtered "Up"
    rows = np.cumsum(raw[:, 1:], axis=0, dtype=np.uint64) % 256
    dtype = np.dtype(">u2") if depth == 16 else np.dtype(np.uint8)
    return rows.astype(np.uint8).view(dtype).reshape(height, width, channels).astype(dtype.newbyteorder("="))


def test_up_filter_wraps_and_is_undone_exactly():
    # Rows that step from 255 to 0 and back: every "Up" difference wraps around 256.
    image = np.zeros((6, 5, 3), dtype=np.uint8)
    image[::2] = 255
    image[:, :, 1] = np.arange(5, dtype=np.uint8) * 60
    np.testing.assert_array_equal(_decode(encode_png(image)), image)


def test_chunks_are_well_formed():
    data = encode_png(np.full((3, 4, 4), 7, dtype=np.uint8))
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    offset, kinds = 8, []
    while offset < len(data):
        length = int.from_bytes(data[offset:offset + 4], "big")
        kind, payload = data[offset + 4:offset + 8], data[offset + 8:offset + 8 + length]
        crc = int.from_bytes(data[offset + 8 + length:offset + 12 + length], "big")
        assert crc == zlib.crc32(kind + payload)
        kinds.append(kind)
        offset += 12 + length
    assert offset == len(data)
    assert kinds == [b"IHDR", b"IDAT", b"IEND"]


def test_compression_level_changes_size_not_pixels():
    rng = np.random.default_rng(3)
    image = (np.add.outer(np.arange(64), np.arange(80))[:, :, None] + rng.integers(0, 3, (64, 80, 3))).astype(np.uint8)
    fast, small = encode_png(image, compression_level=1), encode_png(image, compression_level=9)
    run_length = encode_png(image)
    assert len(small) < len(fast)
    assert len(run_length) not in (len(fast), len(small))  # the default is neither level
    for data in (fast, run_length):
        np.testing.assert_array_equal(_decode(data), _decode(small))
    np.testing.assert_array_equal(_decode(small), image)


@pytest.mark.parametrize("image", [np.zeros((2, 2), np.float64), np.zeros((2, 2), np.int16),
                                   np.zeros((2, 2, 5), np.uint8), np.zeros((0, 3, 3), np.uint8),
                                   np.zeros(4, np.uint8)])
def test_other_layouts_are_refused(image):
    with pytest.raises(ValueError):
        encode_png(image)


def test_writing_a_png_does_not_load_every_pillow_plugin():
    # The reason polyshade.png exists: imageio's Pillow plugin imports all of Pillow's formats.
    code = ("import sys, numpy as np\n"
            "from polyshade.image import encode\n"
            "encode(np.zeros((4, 4, 3), np.uint8), 'x.png')\n"
            "print(sorted(m for m in sys.modules if m.startswith(('PIL', 'imageio'))))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@settings(max_examples=200, deadline=None)
@given(first=st.binary(max_size=300), second=st.binary(max_size=300), repeat=st.integers(0, 400))
def test_adler32_combine_is_zlibs_adler32_of_the_joined_bytes(first, second, repeat):
    from polyshade.png import adler32_combine

    second = second * repeat  # lengths past the modulus 65521, where the combine's reductions matter
    assert adler32_combine(zlib.adler32(first), zlib.adler32(second), len(second)) == zlib.adler32(first + second)


@settings(max_examples=40, deadline=None)
@given(image=hnp.arrays(np.uint8, st.tuples(st.integers(1, 40), st.integers(1, 40), st.sampled_from([1, 3, 4]))),
       piece_bytes=st.integers(1, 700), level=st.sampled_from([None, 0, 1, 9]))
def test_an_image_compressed_in_many_pieces_decodes_to_its_pixels(image, piece_bytes, level):
    import polyshade.png as png

    default, png.PIECE_BYTES = png.PIECE_BYTES, piece_bytes  # many pieces, some of a byte or two
    try:
        data = encode_png(image, compression_level=level)
    finally:
        png.PIECE_BYTES = default
    np.testing.assert_array_equal(_plain_decode(data).reshape(image.shape), image)  # zlib checks the Adler-32
    np.testing.assert_array_equal(_decode(data).reshape(image.shape), image)


def test_the_bytes_do_not_depend_on_the_thread_count():
    from polyshade import workers
    from polyshade.png import PIECE_BYTES

    rng = np.random.default_rng(5)
    image = np.repeat(rng.integers(0, 256, (700, 1, 3), dtype=np.uint8), 1200, axis=1)  # 2.5 MB: pieces
    image[::7, ::5] = 17
    assert image.size > 2 * PIECE_BYTES
    with workers.threads(1):
        one = encode_png(image)
    with workers.threads(2):
        two = encode_png(image)
    assert one == two
    np.testing.assert_array_equal(_decode(one), image)
