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
