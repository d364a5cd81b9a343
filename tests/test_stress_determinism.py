"""Stress: determinism. The same scene gives bit-identical intensities, coverage and depth across
repeated runs and across thread counts (1 vs 2 threads)."""
import numpy as np
import pytest

from polyshade.primitives import icosphere, torus
from stresshelp import MODES, frame, mesh

MESHES = {"sphere": mesh(*icosphere(3)), "torus": mesh(*torus(1.0, 0.4, 32, 16))}


@pytest.mark.parametrize("name", sorted(MESHES))
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("keys", [{}, {"perspective_correct": False, "cull": "none"},
                                  {"camera": {"eye": [0.2, 0.1, 1.2], "near": 0.05}}],
                         ids=["default", "screen-space", "near-clipped"])
def test_bit_identical_across_runs_and_threads(name, mode, keys, every_part_split):
    """Three runs at 2 threads and one at 1 thread: identical intensity, coverage and depth, bit for bit."""
    m = MESHES[name]
    runs = [frame(m, mode, (61, 47), threads=t, **keys) for t in (2, 2, 1, 2)]
    assert runs[0].coverage.any()
    assert runs[0].stats["raster_parts"] == 2 and runs[2].stats["raster_parts"] == 1
    for other in runs[1:]:
        assert np.array_equal(runs[0].intensity, other.intensity)
        assert np.array_equal(runs[0].coverage, other.coverage)
        assert np.array_equal(runs[0].depth, other.depth)
