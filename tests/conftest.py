import numpy as np
import pytest
from hypothesis import settings

from fc.model.vehicle import VehicleParams

settings.register_profile("quadsitl", max_examples=60, deadline=None)
settings.load_profile("quadsitl")


@pytest.fixture
def vehicle() -> VehicleParams:
    return VehicleParams()


def random_unit_quaternion(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def pytest_sessionstart(session: pytest.Session) -> None:
    """Build the fc/sitl processes' ahead-of-time kernels (fc/kernels/jit.py) before any test starts one:
    on a fresh checkout the build takes longer than a process test waits for its plant."""
    from fc.kernels import jit

    if jit.compiled_module() is None:
        raise pytest.UsageError("the ahead-of-time kernel build failed (see the line above)")
