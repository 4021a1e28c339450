from pathlib import Path

import pytest

import physics
from surrogate.config import DoeConfig
from surrogate.design import DesignSpace

QUICK = Path(__file__).resolve().parents[2] / "experiments" / "configs" / "quick.toml"


@pytest.fixture(scope="session")
def quick():
    return physics.load_scenario(QUICK)


@pytest.fixture(scope="session")
def quick_space(quick):
    return DesignSpace.from_scenario(quick, DoeConfig.from_scenario(quick))
