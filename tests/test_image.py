"""polyshade.image: quantisation, the sRGB transfer function, to_output, and atomic writing."""
import os
import stat

import imageio.v3 as iio
import numpy as np
import pytest

from polyshade import image
from polyshade.errors import OutputError
from polyshade.image import quantize, srgb_encode, to_output, write_image


def _read(path):
    path = str(path)
    if path.endswith(".npy"):
        return np.load(path)
    return iio.imread(path, plugin="pillow" if path.endswith((".tif", ".tiff")) else None)


def _leftovers(folder):
    return sorted(name for name in os.listdir(folder) if name.startswith(".polyshade-") or name.endswith(".tmp"))


# ---------------------------------------------------------------------------------------------
# quantize: floor(clamp(I, 0, 1) * 255 + 0.5)


def test_quantize_halves_round_up():
    assert quantize(np.array(0.5 / 255)) == 1
    assert quantize(np.array(1.5 / 255)) == 2
    assert quantize(np.array(127.5 / 255)) == 128
    assert quantize(np.array(254.5 / 255)) == 255
    assert quantize(np.array(0.49 / 255)) == 0


def test_quantize_clamps():
    values = np.array([-1e9, -0.5, 0.0, 1.0, 1.0000001, 7.0, np.inf, -np.inf])
    assert quantize(values).tolist() == [0, 0, 0, 255, 255, 255, 255, 0]


def test_quantize_every_level_round_trips():
    levels = np.arange(256)
    assert np.array_equal(quantize(levels / 255.0), levels)
    out = quantize(np.zeros((4, 5, 3)))
    assert out.dtype == np.uint8 and out.shape == (4, 5, 3)


# ---------------------------------------------------------------------------------------------
# sRGB (IEC 61966-2-1)


@pytest.mark.parametrize("linear, encoded", [
    (0.0, 0.0),
    (0.0031308, 12.92 * 0.0031308),  # the end of the linear segment: 0.040449936
    (0.5, 1.055 * 0.5 ** (1 / 2.4) - 0.055),  # 0.7353569830524495
    (1.0, 1.0),
])
def test_srgb_values(linear, encoded):
    assert float(srgb_encode(np.array(linear))) == pytest.approx(encoded, abs=1e-12)


def test_srgb_is_continuous_monotonic_and_clamped():
    assert float(srgb_encode(np.array(0.5))) == pytest.approx(0.735357, abs=1e-6)
    below, above = srgb_encode(np.array([0.0031308, np.nextafter(0.0031308, 1.0)]))
    assert above - below == pytest.approx(0.0, abs=1e-7)  # the two pieces meet
    ramp = srgb_encode(np.linspace(0.0, 1.0, 1001))
    assert np.all(np.diff(ramp) > 0)
    assert srgb_encode(np.array([-0.5, 2.0])).tolist() == pytest.approx([0.0, 1.0])
    assert quantize(srgb_encode(np.array(0.5))) == 188


# ---------------------------------------------------------------------------------------------
# to_output


def _frame(h=4, w=5):
    rng = np.random.default_rng(1)
    intensity = rng.uniform(-0.2, 1.4, (h, w, 3))
    coverage = rng.random((h, w)) < 0.5
    coverage[0, 0], coverage[0, 1] = True, False
    return intensity, coverage


def test_to_output_rgb():
    intensity, coverage = _frame()
    out = to_output(intensity, coverage)
    assert out.dtype == np.uint8 and out.shape == (4, 5, 3)
    assert np.array_equal(out, quantize(intensity))


def test_to_output_alpha():
    intensity, coverage = _frame()
    out = to_output(intensity, coverage, alpha=True)
    assert out.dtype == np.uint8 and out.shape == (4, 5, 4)
    assert np.array_equal(out[..., :3], quantize(intensity))
    assert np.array_equal(out[..., 3], np.where(coverage, 255, 0))


def test_to_output_float():
    intensity, coverage = _frame()
    out = to_output(intensity, coverage, float_output=True)
    assert out.dtype == np.float64 and out.shape == (4, 5, 3)
    assert np.array_equal(out, intensity)  # unclamped, unquantised
    assert out.max() > 1.0 and out.min() < 0.0
    with_alpha = to_output(intensity, coverage, float_output=True, alpha=True)
    assert with_alpha.dtype == np.float64 and with_alpha.shape == (4, 5, 4)
    assert np.array_equal(with_alpha[..., :3], intensity)
    assert np.array_equal(with_alpha[..., 3], coverage.astype(float))


def test_to_output_srgb():
    intensity, coverage = _frame()
    out = to_output(intensity, coverage, srgb=True)
    assert np.array_equal(out, quantize(srgb_encode(intensity)))
    mid = to_output(np.full((1, 1, 3), 0.5), np.ones((1, 1), bool), srgb=True)
    assert mid.tolist() == [[[188, 188, 188]]]


# ---------------------------------------------------------------------------------------------
# Formats and writing


def _test_image(channels=3):
    y, x = np.mgrid[0:12, 0:16]
    rgb = np.stack([x * 16, y * 20, (x + y) * 9], axis=-1).astype(np.uint8)
    if channels == 4:
        alpha = np.where((x + y) % 3 == 0, 0, 255).astype(np.uint8)[..., None]
        rgb = np.concatenate([rgb, alpha], axis=-1)
    return rgb


@pytest.mark.parametrize("ext", [".png", ".bmp", ".tif", ".tiff"])
def test_lossless_formats_round_trip(tmp_path, ext):
    data = _test_image()
    write_image(tmp_path / f"out{ext}", data)
    back = _read(tmp_path / f"out{ext}")
    assert back.shape == data.shape and back.dtype == np.uint8
    assert np.array_equal(back, data)


@pytest.mark.parametrize("ext", [".png", ".tif"])
def test_alpha_formats_round_trip(tmp_path, ext):
    data = _test_image(4)
    write_image(tmp_path / f"out{ext}", data)
    assert np.array_equal(_read(tmp_path / f"out{ext}"), data)


@pytest.mark.parametrize("ext", [".jpg", ".jpeg"])
def test_jpeg_round_trips_approximately(tmp_path, ext):
    data = _test_image()  # smooth gradients: JPEG keeps them within a few units
    write_image(tmp_path / f"out{ext}", data)
    back = _read(tmp_path / f"out{ext}")
    assert back.shape == data.shape and back.dtype == np.uint8
    assert np.abs(back.astype(int) - data.astype(int)).mean() < 4


def test_npy_round_trips_exactly(tmp_path):
    data = np.random.default_rng(2).normal(size=(6, 7, 4))
    write_image(tmp_path / "out.npy", data)
    back = np.load(tmp_path / "out.npy")
    assert back.dtype == np.float64 and np.array_equal(back, data)


@pytest.mark.parametrize("name", ["out.gif", "out.exr.bak", "out", "out.PNGX"])
def test_unknown_extension(tmp_path, name):
    with pytest.raises(OutputError, match="unknown output format") as info:
        write_image(tmp_path / name, _test_image())
    assert name in str(info.value)
    assert os.listdir(tmp_path) == []
    with pytest.raises(OutputError):
        image.check_writable(tmp_path / name)


def test_extensions_are_case_insensitive(tmp_path):
    write_image(tmp_path / "OUT.PNG", _test_image())
    assert np.array_equal(_read(tmp_path / "OUT.PNG"), _test_image())
    assert image.output_kind("x.NPY") == "float" and image.output_kind("x.Tif") == "image"


def test_float_image_to_png_is_refused(tmp_path):
    with pytest.raises(OutputError, match="8-bit"):
        write_image(tmp_path / "out.png", np.zeros((2, 2, 3)))
    assert os.listdir(tmp_path) == []


def test_alpha_to_jpg_or_bmp_is_refused(tmp_path):
    for name in ("out.jpg", "out.bmp"):
        with pytest.raises(OutputError, match="alpha"):
            write_image(tmp_path / name, _test_image(4))
    assert os.listdir(tmp_path) == []


def test_check_writable(tmp_path):
    image.check_writable(tmp_path / "fine.png")
    with pytest.raises(OutputError, match="does not exist"):
        image.check_writable(tmp_path / "missing" / "x.png")
    (tmp_path / "dir.png").mkdir()
    with pytest.raises(OutputError, match="directory"):
        image.check_writable(tmp_path / "dir.png")


# ---------------------------------------------------------------------------------------------
# Atomic writing


@pytest.mark.parametrize("ext", [".png", ".jpg"])  # polyshade.png's encoder, imageio's
@pytest.mark.parametrize("error", [OutputError, RuntimeError])
def test_failing_encode_leaves_nothing(tmp_path, monkeypatch, error, ext):
    import imageio.v3 as imageio_v3

    import polyshade.png

    def broken(*args, **kwargs):
        raise error("encoder exploded")

    monkeypatch.setattr(imageio_v3, "imwrite", broken)
    monkeypatch.setattr(polyshade.png, "encode_png", broken)
    (tmp_path / f"old{ext}").write_bytes(b"previous")
    with pytest.raises(error, match="exploded"):
        write_image(tmp_path / f"out{ext}", _test_image())
    with pytest.raises(error, match="exploded"):
        write_image(tmp_path / f"old{ext}", _test_image())
    assert sorted(os.listdir(tmp_path)) == [f"old{ext}"]  # no output, no temporary file
    assert (tmp_path / f"old{ext}").read_bytes() == b"previous"


def test_failing_file_write_leaves_no_temp_file(tmp_path, monkeypatch):
    import polyshade.atomic

    class FullDisk:
        """A file whose write fails half-way, as on a full disk."""

        def __init__(self, path, mode):
            self.file = open(path, mode)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.file.close()

        def write(self, data):
            self.file.write(data[:10])
            raise OSError(28, "No space left on device")

    # The atomic writer opens its temporary file with open(); a module global shadows the builtin.
    monkeypatch.setattr(polyshade.atomic, "open", FullDisk, raising=False)
    with pytest.raises(OutputError, match="No space left"):
        write_image(tmp_path / "out.png", _test_image())
    assert os.listdir(tmp_path) == []


def test_failing_write_leaves_no_temp_file_and_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "out.png"
    target.write_bytes(b"previous")

    def failing_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OutputError) as info:
        write_image(target, _test_image())
    assert "out.png" in str(info.value) and "No space left" in str(info.value)
    assert target.read_bytes() == b"previous"
    assert _leftovers(tmp_path) == []
    assert sorted(os.listdir(tmp_path)) == ["out.png"]


def test_unwritable_folder_raises_output_error(tmp_path):
    with pytest.raises(OutputError) as info:
        write_image(tmp_path / "missing" / "out.png", _test_image())
    assert "out.png" in str(info.value)


def test_success_leaves_only_the_file_with_normal_permissions(tmp_path):
    old_umask = os.umask(0o022)
    try:
        write_image(tmp_path / "out.png", _test_image())
        write_image(tmp_path / "out.npy", np.zeros((2, 2, 3)))
    finally:
        os.umask(old_umask)
    assert sorted(os.listdir(tmp_path)) == ["out.npy", "out.png"]
    for name in ("out.png", "out.npy"):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == 0o644, name
    old_umask = os.umask(0o077)
    try:
        write_image(tmp_path / "private.png", _test_image())
    finally:
        os.umask(old_umask)
    assert stat.S_IMODE(os.stat(tmp_path / "private.png").st_mode) == 0o600


def test_overwrite_replaces_the_whole_file(tmp_path):
    target = tmp_path / "out.png"
    target.write_bytes(b"x" * 100000)  # longer than the new image: no stale tail may remain
    write_image(target, _test_image())
    assert np.array_equal(_read(target), _test_image())
    assert target.stat().st_size < 100000
    assert _leftovers(tmp_path) == []


def test_quantize_nan_becomes_zero():
    assert quantize(np.array([np.nan, 0.5, np.nan])).tolist() == [0, 128, 0]
    assert quantize(np.array([0.5 / 255], dtype=np.float32)).tolist() == [1]
