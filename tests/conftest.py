import numpy as np
import pytest

import physics


@pytest.fixture(scope="session")
def paper_bridge():
    return physics.GirderBridge()


@pytest.fixture(scope="session")
def hs20():
    return physics.HS20Truck()


@pytest.fixture(scope="session")
def test_beam():
    """20 m span, 40 elements (the issue's moving-force benchmark beam)."""
    return physics.Beam(span=20.0, EI=1.0e10, mass_per_length=1.0e4, n_elements=40)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
