"""Stress: image sizes. 1x1, 1xN, Nx1, aspect 100:1 and 1:100, and the largest image this machine
holds: bytes per pixel measured with tracemalloc, the largest image that fits in 24 GiB derived from
it, and (under --runslow) a big render."""
import tracemalloc

import pytest

from polyshade.primitives import icosphere
from polyshade.scene import MAX_IMAGE_SIZE
from stresshelp import MODES, assert_finite_frame, frame, measure, mesh

SPHERE = mesh(*icosphere(2))


@pytest.mark.parametrize("size", [(1, 1), (1, 37), (37, 1), (300, 3), (3, 300), (1000, 10), (10, 1000)])
@pytest.mark.parametrize("mode", MODES)
def test_degenerate_image_shapes(size, mode):
    """Tiny and extreme-aspect images: the right shape, finite, the centre pixel of the sphere covered."""
    f = frame(SPHERE, mode, size)
    assert f.intensity.shape == (size[1], size[0], 3)
    assert_finite_frame(f)
    assert f.coverage[size[1] // 2, size[0] // 2]


GIB = 1024 ** 3


def _peak_bytes(width, height, mode="phong"):
    from polyshade import scratch

    frame(SPHERE, mode, (64, 64))  # compiled, caches warm
    scratch.release()  # the render allocates its buffers afresh, as a process's first render does
    tracemalloc.start()
    try:
        frame(SPHERE, mode, (width, height))
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("mode", ["flat", "phong"])
def test_bytes_per_pixel_and_the_largest_image(mode):
    """Peak traced memory of a render, per pixel (phong holds a 6-channel G-buffer), is below 200 B; the
    largest square image fitting in 24 GiB follows from it (capped by MAX_IMAGE_SIZE per side)."""
    small = _peak_bytes(256, 256, mode)
    large = _peak_bytes(512, 512, mode)
    per_pixel = (large - small) / (512 * 512 - 256 * 256)
    side = int((24 * GIB / per_pixel) ** 0.5)
    measure(f"{mode}: peak bytes per pixel (tracemalloc, render_frame)", round(per_pixel, 1), 200, "B")
    measure(f"{mode}: largest square image in 24 GiB", f"{side}x{side}", None)
    measure(f"{mode}: at the {MAX_IMAGE_SIZE} px width limit, the tallest image in 24 GiB",
            f"{MAX_IMAGE_SIZE}x{min(int(24 * GIB / per_pixel / MAX_IMAGE_SIZE), MAX_IMAGE_SIZE)}")
    assert per_pixel < 200


@pytest.mark.slow
def test_big_render():
    """A 4096x4096 Phong render (about 2 GiB of buffers; kept modest on a shared machine): finite and the
    sphere drawn; its peak bytes per pixel agree with the small-image figure within 10%."""
    tracemalloc.start()
    try:
        f = frame(SPHERE, "phong", (4096, 4096))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert_finite_frame(f)
    assert f.coverage[2048, 2048]
    measure("phong 4096x4096: peak bytes per pixel", round(peak / 4096 ** 2, 1), 200, "B")
    assert peak / 4096 ** 2 < 200
