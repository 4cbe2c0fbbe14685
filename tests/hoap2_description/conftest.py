import pytest

from hoap2_description.models import load_mujoco_model, load_pinocchio_model


@pytest.fixture(scope="module")
def pin_model():
    """Free-flyer Pinocchio model of HOAP-2."""
    return load_pinocchio_model()


@pytest.fixture(scope="module")
def mj_model():
    """Plain MuJoCo model of HOAP-2 with a free joint on ``trunk``."""
    return load_mujoco_model()
