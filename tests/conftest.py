import numpy as np
import pytest

from tslip import Model


@pytest.fixture(scope="session")
def embedded():
    return Model(name="embedded")


@pytest.fixture(scope="session")
def cpp():
    return Model(name="cpp")


@pytest.fixture
def rng():
    """Seeded afresh for each test: its draws do not depend on which tests ran before it in
    the same worker process (the tests run in parallel, files assigned as workers free up)."""
    return np.random.default_rng(12345)
