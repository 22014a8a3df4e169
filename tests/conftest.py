"""Settings for the whole suite.

Hypothesis runs derandomised (the same examples on every run and machine, so CI's verdict does
not depend on luck), without its per-example deadline and without the "input generation is slow"
health check: both measure the machine's speed, and the suite must pass on a loaded 2-core
machine. Examples still shrink and fail as usual; a test's own ``@settings`` refines these.
"""

import pytest
from hypothesis import HealthCheck, settings

from mtrc.kinematics.model import RobotModel

settings.register_profile(
    "mtrc",
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    database=None,
)
settings.load_profile("mtrc")


@pytest.fixture(scope="session")
def model() -> RobotModel:
    """The robot model, built once for the whole run; a module may define its own."""
    return RobotModel.build()
