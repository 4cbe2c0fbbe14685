import mujoco
import numpy as np
import pytest

from hoap2_description.configuration import (
    EFFORT_LIMITS,
    LOWER_LIMITS,
    UPPER_LIMITS,
    VELOCITY_LIMITS,
)
from hoap2_description.joints import JOINT_NAMES
from hoap2_description.poses import SOLE_FRAMES
from hoap2_description.sensors import FOOT_SENSOR_NAMES, FOOT_SENSOR_POSITIONS
from sim.exceptions import SimulationParameterError
from sim.model import ServoGains, build_model, pad_name


@pytest.fixture(scope="module")
def model():
    return build_model(ServoGains(kp=123.0, kv=4.5, armature=0.03, damping=0.07))


def test_solver_options(model):
    assert model.opt.timestep == 0.001
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_one_servo_per_joint_in_canonical_order_with_the_given_gains(model):
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names == list(JOINT_NAMES)
    for i, name in enumerate(JOINT_NAMES):
        assert model.joint(model.actuator_trnid[i, 0]).name == name
    np.testing.assert_array_equal(model.actuator_gainprm[:, 0], 123.0)
    np.testing.assert_array_equal(model.actuator_biasprm[:, 1:3], [[-123.0, -4.5]] * 25)
    np.testing.assert_allclose(model.actuator_forcerange, np.c_[-EFFORT_LIMITS, EFFORT_LIMITS])
    np.testing.assert_allclose(model.actuator_ctrlrange,
                               np.c_[-VELOCITY_LIMITS, VELOCITY_LIMITS])
    np.testing.assert_allclose(model.actuator_actrange, np.c_[LOWER_LIMITS, UPPER_LIMITS])
    dofs = [model.jnt_dofadr[model.joint(n).id] for n in JOINT_NAMES]
    np.testing.assert_array_equal(model.dof_armature[dofs], 0.03)
    np.testing.assert_array_equal(model.dof_damping[dofs], 0.07)


def _can_collide(model, a, b):
    return bool(model.geom_contype[a] & model.geom_conaffinity[b]
                or model.geom_contype[b] & model.geom_conaffinity[a])


def test_the_robot_collides_with_the_floor_only_and_stands_on_its_pads(model):
    floor = model.geom("floor").id
    robot = [g for g in range(model.ngeom) if g != floor]
    for i, a in enumerate(robot):
        for b in robot[i + 1:]:
            assert not _can_collide(model, a, b)
    pads = {model.geom(pad_name(s)).id for s in FOOT_SENSOR_NAMES}
    for frame in SOLE_FRAMES.values():
        foot = model.body_parentid[model.body(frame).id]
        for g in np.flatnonzero(np.isin(model.geom_bodyid, [foot, model.body(frame).id])):
            assert _can_collide(model, g, floor) == (g in pads)
    torso = np.flatnonzero(model.geom_bodyid == model.body("torso").id)
    assert any(_can_collide(model, g, floor) for g in torso)  # a fall lands on the body
    np.testing.assert_array_equal(model.geom_friction[floor, 0], 1.0)


def test_pads_sit_at_the_sensor_corners_of_each_sole(model):
    for side, frame in SOLE_FRAMES.items():
        sole = model.body(frame).id
        positions = np.array([model.geom_pos[model.geom(pad_name(s)).id]
                              for s in FOOT_SENSOR_NAMES if s.startswith(side)])
        assert all(model.geom_bodyid[model.geom(pad_name(s)).id] == sole
                   for s in FOOT_SENSOR_NAMES if s.startswith(side))
        on_side = [i for i, s in enumerate(FOOT_SENSOR_NAMES) if s.startswith(side)]
        np.testing.assert_allclose(positions[:, :2], FOOT_SENSOR_POSITIONS[on_side])
        np.testing.assert_allclose(np.ptp(positions[:, :2], axis=0), (0.083, 0.047))  # HOAP-3
        np.testing.assert_allclose(positions[:, :2].mean(axis=0), 0.0, atol=1e-12)
        radius = model.geom_size[model.geom(pad_name(f"{side}_foot_front_left")).id, 0]
        np.testing.assert_allclose(positions[:, 2], radius)  # bottoms on the sole plane


def test_invalid_gains_are_rejected():
    with pytest.raises(SimulationParameterError, match="kv"):
        ServoGains(kv=-1.0)
    with pytest.raises(SimulationParameterError, match="kp"):
        ServoGains(kp=0.0)
    with pytest.raises(SimulationParameterError, match="friction"):
        build_model(friction=-0.5)
