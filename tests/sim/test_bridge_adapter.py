import subprocess
import sys

import numpy as np
import pytest

from hw.adapter import RobotAdapter
from hw.bridge import EMULATED_ADAPTER, load_class
from sim.bridge_adapter import SimulationAdapter
from sim.exceptions import SimulationParameterError


def test_hw_never_imports_sim_and_the_bridge_loads_the_emulation_by_name():
    code = ("import sys, hw, hw.bridge, hw.hoap2, hw.safety, hw.vendor, hw.faultproxy; "
            "assert 'sim' not in sys.modules, 'sim imported'; "
            "from hw.adapter import RobotAdapter; "
            "cls = hw.bridge.load_class(hw.bridge.EMULATED_ADAPTER, RobotAdapter, '--emulated'); "
            "assert cls.__name__ == 'SimulationAdapter' and 'sim' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
    assert load_class(EMULATED_ADAPTER, RobotAdapter, "--emulated") is SimulationAdapter


def test_the_emulation_is_the_simulation_stepped_one_period_at_a_time(emulated):
    assert emulated.lockstep and emulated.servo_period == 0.01
    assert len(emulated.joint_names) == 25
    start = emulated.read()
    np.testing.assert_allclose(emulated.safe_pose, emulated.limits.clip(start.q))
    np.testing.assert_array_equal(emulated.servo_targets(), emulated.safe_pose)
    target = emulated.limits.clip(emulated.safe_pose + 0.02)
    for _ in range(20):
        emulated.write(target)
        emulated.step()
    frame = emulated.read()
    assert frame.time == pytest.approx(start.time + 0.2)
    np.testing.assert_allclose(frame.q, target, atol=0.01)  # the servos followed
    assert not emulated.fallen
    assert len(emulated.written_targets) == 20


def test_a_start_pose_can_be_given():
    robot = SimulationAdapter(q0=np.zeros(25))
    robot.open()
    np.testing.assert_allclose(robot.read().q, 0.0, atol=1e-9)


def test_a_gap_robot_can_be_emulated_and_reports_no_base_pose():
    nominal, gap = SimulationAdapter(), SimulationAdapter(robot="sim-gap:3")
    for adapter in (nominal, gap):
        adapter.open()
    assert np.all(np.isfinite(nominal.read().base_pose))
    assert np.all(np.isnan(gap.read().base_pose))
    assert gap.simulation.model.body_mass.sum() != nominal.simulation.model.body_mass.sum()


def test_a_bad_robot_spec_is_refused_with_the_choices():
    with pytest.raises(SimulationParameterError, match="sim-gap:SEED"):
        SimulationAdapter(robot="sim-gap:three")


def test_reset_on_connect_stands_the_emulated_robot_at_home_again_for_each_host():
    """As an operator resets the robot between runs: each new host session finds it at home,
    settled, its clock at 0, with its own sensor noise (a gap robot); without it, nothing."""
    kept = SimulationAdapter()
    kept.open()
    assert not kept.host_connected()
    robot = SimulationAdapter(robot="sim-gap:3", reset_settle=0.2)
    robot.open()
    home = robot.read().q
    for _ in range(30):
        robot.write(home + 0.3 * (np.arange(25) == 3))
        robot.step()
    assert robot.read().time > 0.2
    gyros = []
    for _ in range(2):
        assert robot.host_connected()
        frame = robot.read()
        assert frame.time == 0.0 and np.allclose(frame.q, home, atol=0.02)
        np.testing.assert_allclose(robot.servo_targets(), robot.limits.clip(frame.q))
        gyros.append(frame.gyro)
    assert robot.resets == 2 and not np.array_equal(*gyros)  # another run, another noise draw
