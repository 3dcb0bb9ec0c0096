import os

import pytest

from f18_sim.core.params import load_params


@pytest.fixture(scope="session", params=["FC1", "FC2"])
def params(request):
    return load_params(condition=request.param)


@pytest.fixture(scope="session")
def fc1():
    return load_params(condition="FC1")

# Every test run is isolated: localhost-only discovery, no deprecated override; each graph test leases its own domain.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
