import numpy as np
import pytest

from tslip import Model


@pytest.fixture(scope="session")
def embedded():
    return Model(name="embedded")


@pytest.fixture(scope="session")
def cpp():
    return Model(name="cpp")


@pytest.fixture(scope="session")
def rng():
    return np.random.default_rng(12345)
