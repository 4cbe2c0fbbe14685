import mujoco
import numpy as np
import pytest

from hoap2_description.configuration import (
    EFFORT_LIMITS,
    LOWER_LIMITS,
    UPPER_LIMITS,
    VELOCITY_LIMITS,
    from_mujoco_qpos,
    from_pinocchio_q,
    to_mujoco_qpos,
    to_pinocchio_q,
)
from hoap2_description.exceptions import InvalidConfigurationError
from hoap2_description.joints import JOINT_NAMES, JOINTS
from hoap2_description.models import load_mujoco_model, load_pinocchio_model

QUATERNION_XYZW = np.array([0.1, 0.2, 0.3, 0.9]) / np.linalg.norm([0.1, 0.2, 0.3, 0.9])
BASE = np.array([0.1, -0.2, 0.3, *QUATERNION_XYZW])


def test_limit_arrays_follow_joints_py():
    assert LOWER_LIMITS.shape == UPPER_LIMITS.shape == (25,)
    np.testing.assert_array_equal(LOWER_LIMITS, [j.lower for j in JOINTS])
    np.testing.assert_array_equal(UPPER_LIMITS, [j.upper for j in JOINTS])
    np.testing.assert_array_equal(VELOCITY_LIMITS, 5.0)
    np.testing.assert_array_equal(EFFORT_LIMITS, 9.0)
    assert np.all(LOWER_LIMITS < UPPER_LIMITS)


def test_pinocchio_mapping_goes_by_name(pin_model):
    for index, name in enumerate(JOINT_NAMES):
        q = np.zeros(25)
        q[index] = 0.5
        q_pin = to_pinocchio_q(pin_model, q)
        joint = pin_model.getJointId(name)
        assert q_pin[pin_model.idx_qs[joint]] == 0.5
        assert np.count_nonzero(q_pin[7:]) == 1


def test_pinocchio_round_trip_keeps_joints_and_base(pin_model):
    q = np.linspace(-0.5, 0.5, 25)
    q_pin = to_pinocchio_q(pin_model, q, BASE)
    np.testing.assert_array_equal(q_pin[:7], BASE)  # Pinocchio's quaternion is xyzw too
    back, base = from_pinocchio_q(pin_model, q_pin)
    np.testing.assert_array_equal(back, q)
    np.testing.assert_array_equal(base, BASE)
    np.testing.assert_array_equal(to_pinocchio_q(pin_model, q)[3:7], [0, 0, 0, 1])


def test_mujoco_round_trip_reorders_the_quaternion(mj_model):
    q = np.linspace(-0.5, 0.5, 25)
    qpos = to_mujoco_qpos(mj_model, q, BASE)
    data = mujoco.MjData(mj_model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(mj_model, data)
    trunk = mj_model.body("trunk").id
    np.testing.assert_allclose(data.xquat[trunk], BASE[[6, 3, 4, 5]], atol=1e-12)
    np.testing.assert_allclose(data.xpos[trunk], BASE[:3], atol=1e-12)
    for name, value in zip(JOINT_NAMES, q, strict=True):
        assert data.joint(name).qpos[0] == value
    back, base = from_mujoco_qpos(mj_model, qpos)
    np.testing.assert_array_equal(back, q)
    np.testing.assert_allclose(base, BASE, atol=1e-15)


def test_fixed_base_models_take_no_base_pose():
    fixed_pin = load_pinocchio_model(floating_base=False)
    fixed_mj = load_mujoco_model(floating_base=False)
    q = np.full(25, 0.1)
    assert from_pinocchio_q(fixed_pin, to_pinocchio_q(fixed_pin, q))[1] is None
    assert from_mujoco_qpos(fixed_mj, to_mujoco_qpos(fixed_mj, q))[1] is None
    with pytest.raises(InvalidConfigurationError, match="fixed-base Pinocchio"):
        to_pinocchio_q(fixed_pin, q, BASE)
    with pytest.raises(InvalidConfigurationError, match="fixed-base MuJoCo"):
        to_mujoco_qpos(fixed_mj, q, BASE)


def test_bad_inputs_are_named(pin_model, mj_model):
    with pytest.raises(InvalidConfigurationError, match=r"shape \(20,\), expected \(25,\)"):
        to_pinocchio_q(pin_model, np.zeros(20))
    with pytest.raises(InvalidConfigurationError, match="unit quaternion"):
        to_mujoco_qpos(mj_model, np.zeros(25), np.array([0, 0, 0, 0, 0, 0, 2.0]))
    with pytest.raises(InvalidConfigurationError, match=r"expected \(7,\)"):
        to_pinocchio_q(pin_model, np.zeros(25), np.zeros(3))
    with pytest.raises(InvalidConfigurationError, match="MuJoCo configuration has shape"):
        from_mujoco_qpos(mj_model, np.zeros(5))
