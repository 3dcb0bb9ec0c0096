import pytest

from f18_sim.core.params import load_params


@pytest.fixture(scope="session", params=["FC1", "FC2"])
def params(request):
    return load_params(condition=request.param)


@pytest.fixture(scope="session")
def fc1():
    return load_params(condition="FC1")
