import subprocess
import sys

import numpy as np
import pytest

import middeck


@pytest.fixture(scope="session")
def dice():
    return middeck.preset("dice-shuttle-1997")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def pytest_collection_modifyitems(config, items):
    # the browser pass is part of the slow tier (.ci/run runs it after the everyday tier)
    for item in items:
        if item.get_closest_marker("browser") is not None:
            item.add_marker(pytest.mark.slow)


def pytest_configure(config):
    """On a cold numba cache (a fresh clone), compile the kernels once before the workers start,
    one process per warm-up case at once, instead of in every worker (each worker would compile
    every kernel its tests touch, the same kernels in both): about a minute less on two cores."""
    if hasattr(config, "workerinput") or config.getoption("collectonly", False):
        return
    from middeck.warmup import WARMUP_CASES, compiled_ahead

    if compiled_ahead():
        return
    code = "import sys; from middeck.warmup import warmup_case; warmup_case(sys.argv[1])"
    procs = [subprocess.Popen([sys.executable, "-c", code, name]) for name in WARMUP_CASES]
    for p in procs:
        p.wait()
