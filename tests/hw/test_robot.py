"""``execute`` against the real MuJoCo backend, with and without the safety layer in front."""

import numpy as np
import pytest

import sim
from hw.robot import Robot, execute
from hw.safety import SafeRobot

KNEE = 9  # left_knee in the canonical order


@pytest.fixture
def plan():
    """(T, 25) rad: hold the start pose, then ask the knee to jump out of its range."""
    start = sim.Simulation().read().q
    targets = np.tile(start, (30, 1))
    targets[10:, KNEE] = 3.0  # the knee's upper limit is 130° = 2.27 rad
    return targets


def test_q_cmd_records_what_the_safety_layer_let_through(plan):
    backend = sim.MujocoRobot(sim.Simulation())
    robot = SafeRobot(backend)
    assert isinstance(robot, Robot)
    log = execute(robot, plan, metadata={"run": "test"})
    assert len(log) == len(plan) and log.joint_names == backend.joint_names
    np.testing.assert_array_equal(log.q_cmd[:10], plan[:10])  # safe commands pass unchanged
    step = backend.limits.velocity[KNEE] * backend.command_period
    np.testing.assert_allclose(np.diff(log.q_cmd[9:, KNEE]), step)  # ramps at the speed limit
    assert np.all(log.q_cmd[:, KNEE] <= backend.limits.upper[KNEE])
    np.testing.assert_array_equal(log.q_cmd[-1], robot.last_safe_command)
    assert np.all(log.q_cmd[10:, KNEE] < plan[10:, KNEE])
    np.testing.assert_allclose(np.diff(log.time), backend.command_period)
    assert log.metadata == {"command_period": backend.command_period, "run": "test"}
    assert log.q[-1, KNEE] > log.q[9, KNEE] + 0.5 * (log.q_cmd[-1, KNEE] - log.q_cmd[9, KNEE])


def test_without_a_safety_layer_q_cmd_is_the_plan_as_submitted(plan):
    log = execute(sim.MujocoRobot(sim.Simulation()), plan)
    np.testing.assert_array_equal(log.q_cmd, plan)


def test_a_stop_ends_the_run_after_the_period_it_says_so(plan):
    robot = SafeRobot(sim.MujocoRobot(sim.Simulation()))
    asked = []

    def stop(commands, frames):
        asked.append((len(commands), len(frames)))
        return len(frames) == 7

    log = execute(robot, plan, stop=stop)
    assert len(log) == 7 and asked == [(k, k) for k in range(1, 8)]
    np.testing.assert_array_equal(log.q_cmd, plan[:7])
