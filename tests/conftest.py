import numpy as np
import pytest

from grasp.config import load_config
from grasp.diagram import make_grasp_diagram


@pytest.fixture
def config():
    return load_config()


@pytest.fixture(scope="module")
def box_diagram():
    return make_grasp_diagram(load_config())


def pytest_configure(config):
    np.set_printoptions(precision=4, suppress=True)
