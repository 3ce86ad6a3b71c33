import numpy as np
import pytest
from hypothesis import settings

from fc.vehicle import VehicleParams

settings.register_profile("quadsitl", max_examples=60, deadline=None)
settings.load_profile("quadsitl")


@pytest.fixture
def vehicle() -> VehicleParams:
    return VehicleParams()


def random_unit_quaternion(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)
