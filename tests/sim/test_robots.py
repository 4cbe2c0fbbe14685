import numpy as np
import pytest

from hoap2_description.poses import home_pose
from hoap2_description.sensors import SensorLog
from hw.robot import execute
from hw.safety import SafeRobot
from sim.backend import MujocoRobot
from sim.exceptions import SimulationParameterError
from sim.gap import RobotGap
from sim.model import ServoGains
from sim.robots import make_robot, noise_seed, parse_robot_spec
from sim.simulation import Simulation

TARGETS = np.tile(home_pose(), (80, 1))
TARGETS[:, 2:4] += 0.1 * np.sin(np.linspace(0, 2 * np.pi, 80))[:, None]


def test_specs_name_the_nominal_robot_or_a_seeded_gap():
    assert parse_robot_spec("sim") is None
    assert parse_robot_spec("sim-gap:4") == RobotGap.from_seed(4)


@pytest.mark.parametrize("spec", ["sim-gap", "sim-gap:", "sim-gap:-1", "sim-gap:x", "mujoco"])
def test_a_bad_spec_lists_the_choices(spec):
    with pytest.raises(SimulationParameterError, match=r"robot '.*': expected one of sim, "
                                                       r"sim-gap:SEED"):
        parse_robot_spec(spec)


def test_the_nominal_spec_is_todays_robot_bit_for_bit():
    factory = make_robot("sim", kp=300.0, kv=3.0, friction=1.0, command_period=0.01, seed=5,
                         settle=0.3)
    robot = factory(object())  # the planner passes its config, which is not needed
    assert isinstance(robot, SafeRobot) and factory.gap is None
    log = execute(robot, TARGETS)
    simulation = Simulation(command_period=0.01, seed=5, gains=ServoGains(kp=300.0, kv=3.0),
                            friction=1.0)
    simulation.reset(home_pose(), settle=0.3)
    today = execute(SafeRobot(MujocoRobot(simulation)), TARGETS)
    for name in SensorLog.ARRAYS:
        np.testing.assert_array_equal(getattr(log, name), getattr(today, name))
    assert log.metadata == today.metadata


def test_a_gap_robot_gets_new_sensor_noise_every_episode_reproducibly():
    def gyro_of_two_episodes():
        factory = make_robot("sim-gap:1", kp=300.0, kv=3.0, seed=9, settle=0.2)
        logs = [execute(factory(), TARGETS) for _ in range(2)]
        assert factory.episodes == 2 and factory.gap == RobotGap.from_seed(1)
        assert np.all(np.isnan(logs[0].base_pose))
        truth = factory.last_robot.ground_truth().log
        assert np.all(np.isfinite(truth.base_pose))
        return [log.gyro for log in logs]

    first, second = gyro_of_two_episodes(), gyro_of_two_episodes()
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    assert not np.array_equal(first[0], first[1])


def test_noise_seeds_are_their_own_stream():
    seeds = {noise_seed(3, run) for run in range(10)}
    assert len(seeds) == 10
    assert np.random.default_rng(noise_seed(3, 0)).random() != np.random.default_rng(3).random()
