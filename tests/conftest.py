"""Shared test options and fixtures.

Options:
    --runslow       also run the tests marked ``@pytest.mark.slow`` (skipped by default)
    --regen-golden  rewrite tests/golden/*.png from the current renderer instead of comparing
                    (see tests/test_golden.py; look at the new images before committing them)
"""
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False,
                     help="also run the tests marked slow (skipped by default)")
    parser.addoption("--regen-golden", action="store_true", default=False,
                     help="rewrite the golden images of tests/test_golden.py instead of comparing")


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: long-running test, run only with --runslow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip_slow = pytest.mark.skip(reason="slow: give --runslow to run it")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip_slow)


@pytest.fixture(scope="session")
def repo_root():
    """The repository's root folder (holds meshes/, polyshade/, tests/)."""
    return REPO_ROOT


@pytest.fixture(scope="session")
def meshes_dir():
    """The sample meshes made by meshes/make_meshes.py."""
    return REPO_ROOT / "meshes"


@pytest.fixture(scope="session")
def regen_golden(request):
    """True when the run was asked to rewrite the golden images (--regen-golden)."""
    return bool(request.config.getoption("--regen-golden"))


@pytest.fixture
def every_part_split(monkeypatch):
    """Split every parallel kernel's work into one part per thread however small the frame.

    polyshade keeps small work in one part (polyshade.workers.parts_for), so without this a test
    comparing thread counts on a small frame would compare one-part runs and could not catch a
    result that depends on how the work is split.
    """
    from polyshade import pipeline
    from polyshade.kernels import clip, lighting, shade

    for module, name in ((clip, "MIN_VERTICES_PER_PART"), (clip, "MIN_FACES_PER_PART"),
                         (lighting, "MIN_POINTS_PER_PART"), (shade, "MIN_PIXELS_PER_BAND"),
                         (shade, "MIN_LIT_PIXELS_PER_BAND"), (pipeline, "MIN_RASTER_WORK_PER_BAND")):
        monkeypatch.setattr(module, name, 1)
