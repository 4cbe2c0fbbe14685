import numpy as np
import pytest

from hoap2_description.configuration import LOWER_LIMITS, UPPER_LIMITS, VELOCITY_LIMITS
from hoap2_description.joints import JOINT_NAMES
from hoap2_description.poses import home_pose
from hoap2_description.sensors import SensorLog
from hw.robot import Robot, execute
from sim.backend import MujocoRobot
from sim.exceptions import InvalidCommandError, SimulationError
from sim.gap import RobotGap
from sim.noise import GAP_NOISE
from sim.simulation import Simulation


def sway(periods=100):
    """(periods, 25) targets: the home pose with a 0.1 rad hip-roll sway."""
    targets = np.tile(home_pose(), (periods, 1))
    rolls = [JOINT_NAMES.index("left_hip_roll"), JOINT_NAMES.index("right_hip_roll")]
    targets[:, rolls] -= 0.1 * np.sin(np.linspace(0, 2 * np.pi, periods))[:, None]
    return targets


def test_is_a_robot_with_the_canonical_joints_and_their_limits():
    robot = MujocoRobot()
    assert isinstance(robot, Robot)
    assert robot.joint_names == JOINT_NAMES
    assert robot.command_period == 0.01
    assert robot.limits.joint_names == JOINT_NAMES
    np.testing.assert_array_equal(robot.limits.lower, LOWER_LIMITS)
    np.testing.assert_array_equal(robot.limits.upper, UPPER_LIMITS)
    np.testing.assert_array_equal(robot.limits.velocity, VELOCITY_LIMITS)


def test_execute_gives_the_same_log_as_running_the_simulation():
    with MujocoRobot(Simulation(seed=3)) as robot:
        through_robot = execute(robot, sway())
    direct = Simulation(seed=3).run(sway())
    for name in SensorLog.ARRAYS:
        np.testing.assert_array_equal(getattr(through_robot, name), getattr(direct, name))
    assert through_robot.joint_names == JOINT_NAMES


def test_sync_without_a_command_holds_the_starting_pose():
    robot = MujocoRobot()
    start = robot.read()
    for _ in range(50):
        robot.sync()
    frame = robot.read()
    assert frame.time == pytest.approx(0.5)
    np.testing.assert_allclose(frame.q, start.q, atol=0.02)
    np.testing.assert_allclose(frame.base_pose[:3], start.base_pose[:3], atol=0.005)


def test_bad_commands_and_a_closed_robot_raise():
    robot = MujocoRobot()
    with pytest.raises(InvalidCommandError, match="shape"):
        robot.command(np.zeros(20))
    robot.close()
    with pytest.raises(SimulationError, match="closed"):
        robot.command(home_pose())
    with pytest.raises(SimulationError, match="closed"):
        robot.sync()


def test_ground_truth_logs_every_period_exactly_beside_what_read_reports():
    simulation = Simulation(gap=RobotGap.from_seed(2), noise=GAP_NOISE, seed=3)
    simulation.reset(settle=0.2)
    robot = MujocoRobot(simulation)
    log = execute(robot, sway(60))
    truth = robot.ground_truth()
    assert len(truth.log) == len(log) == 60 and truth.dq.shape == (60, 25)
    assert np.all(np.isnan(log.base_pose)) and np.all(np.isfinite(truth.log.base_pose))
    np.testing.assert_array_equal(truth.log.time, log.time)
    np.testing.assert_array_equal(truth.log.q, log.q)
    np.testing.assert_array_equal(truth.log.q_cmd, sway(60))
    assert np.abs(truth.log.gyro - log.gyro).max() > 0.005  # the noise is not in the truth
    assert truth.log.metadata["fallen"] is False
    hip = JOINT_NAMES.index("left_hip_roll")  # the sway's velocity shows in dq
    assert np.abs(truth.dq[:, hip]).max() > 0.1
