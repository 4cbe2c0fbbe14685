"""The safety layer's rules, each against a small in-process backend that records what it gets."""

from __future__ import annotations

import numpy as np
import pytest

from hoap2_description.joints import JOINT_NAMES
from hoap2_description.sensors import SensorFrame
from hw.exceptions import (
    CommandShapeError,
    EmergencyStopError,
    NonFiniteCommandError,
    UnsafeCommandError,
)
from hw.limits import JointLimits
from hw.robot import Robot, execute
from hw.safety import SafeRobot

PERIOD = 0.01
LIMITS = JointLimits.for_joints(JOINT_NAMES)
N = len(JOINT_NAMES)


class RecordingBackend:
    """A backend whose servos reach each target at once; it keeps every target it was sent."""

    joint_names = JOINT_NAMES
    command_period = PERIOD
    limits = LIMITS

    def __init__(self, q0=None):
        self.q = np.zeros(N) if q0 is None else np.array(q0, dtype=float)
        self.received: list[np.ndarray] = []
        self.syncs = 0
        self.closed = False

    def command(self, q_target):
        self.received.append(np.array(q_target))
        self.q = np.array(q_target)

    def sync(self):
        self.syncs += 1

    def read(self):
        return SensorFrame(self.syncs * PERIOD, self.q.copy(), np.zeros(3), np.zeros(3),
                           np.zeros(8))

    def close(self):
        self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()


def step_limit():
    return LIMITS.velocity * PERIOD


def test_safe_robot_is_a_robot_with_the_backends_limits():
    robot = SafeRobot(RecordingBackend())
    assert isinstance(robot, Robot)
    assert robot.joint_names == JOINT_NAMES
    assert robot.limits is LIMITS
    assert robot.command_period == PERIOD


def test_targets_out_of_range_are_clamped_and_counted():
    backend = RecordingBackend()
    robot = SafeRobot(backend)
    target = np.zeros(N)
    target[3] = 10.0  # right knee, far above its upper limit
    for _ in range(200):
        robot.command(target)
        robot.sync()
    assert backend.received[-1][3] == pytest.approx(LIMITS.upper[3])
    assert all(np.all(q <= LIMITS.upper) and np.all(q >= LIMITS.lower) for q in backend.received)
    assert robot.counters["position_clamps"] == 200


def test_speed_is_limited_per_command_period_from_the_measured_pose():
    q0 = LIMITS.clip(np.full(N, 0.2))
    backend = RecordingBackend(q0)
    robot = SafeRobot(backend)
    target = LIMITS.clip(np.full(N, -0.5))
    robot.command(target)
    np.testing.assert_allclose(backend.received[0], np.maximum(target, q0 - step_limit()))
    steps = [robot.command(target) or backend.received[-1] for _ in range(30)]
    np.testing.assert_allclose(steps[-1], target)
    moves = np.abs(np.diff([q0, backend.received[0], *steps], axis=0))
    assert np.all(moves <= step_limit() + 1e-12)
    assert robot.counters["velocity_clamps"] > 0


def test_small_moves_pass_unchanged():
    backend = RecordingBackend()
    robot = SafeRobot(backend)
    target = LIMITS.clip(0.5 * step_limit())
    robot.command(target)
    np.testing.assert_array_equal(backend.received[0], target)
    assert robot.counters["position_clamps"] == robot.counters["velocity_clamps"] == 0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_targets_are_refused_and_never_forwarded(bad):
    backend = RecordingBackend()
    robot = SafeRobot(backend)
    target = np.zeros(N)
    target[7] = bad
    with pytest.raises(NonFiniteCommandError, match=JOINT_NAMES[7]):
        robot.command(target)
    assert backend.received == []
    assert robot.counters["rejected_nonfinite"] == 1


@pytest.mark.parametrize("bad", [np.zeros(N - 1), np.zeros((N, 1)), np.zeros(N + 1), "abc",
                                 [None] * N])
def test_wrong_size_targets_are_refused(bad):
    backend = RecordingBackend()
    robot = SafeRobot(backend)
    with pytest.raises(UnsafeCommandError):
        robot.command(bad)
    assert backend.received == []
    assert robot.counters["rejected_shape"] + robot.counters["rejected_nonfinite"] == 1


def test_shape_errors_are_typed():
    with pytest.raises(CommandShapeError, match=rf"\({N},\)"):
        SafeRobot(RecordingBackend()).command(np.zeros(3))


def test_missing_commands_hold_the_last_safe_target_and_trip_the_watchdog():
    backend = RecordingBackend()
    robot = SafeRobot(backend, watchdog_periods=3)
    target = np.full(N, 0.01)
    robot.command(target)
    robot.sync()
    held = backend.received[-1]
    for period in range(1, 6):
        robot.sync()
        np.testing.assert_array_equal(backend.received[-1], held)
        assert robot.watchdog_tripped == (period >= 3)
    assert robot.counters["watchdog_holds"] == 5
    assert robot.counters["watchdog_trips"] == 1
    robot.command(target)
    robot.sync()
    assert not robot.watchdog_tripped
    assert backend.syncs == 7


def test_emergency_stop_latches_and_holds_the_measured_pose():
    backend = RecordingBackend()
    robot = SafeRobot(backend)
    target = LIMITS.clip(np.full(N, 0.3))
    for _ in range(3):
        robot.command(target)
        robot.sync()
    measured = backend.q.copy()
    robot.emergency_stop()
    np.testing.assert_array_equal(backend.received[-1], measured)
    sent = len(backend.received)
    for _ in range(3):
        with pytest.raises(EmergencyStopError):
            robot.command(target)
        robot.sync()
    assert len(backend.received) == sent  # nothing new reached the servos
    assert robot.counters["rejected_estop"] == 3
    assert robot.estopped
    robot.clear_emergency_stop()
    robot.command(target)
    assert np.all(np.abs(backend.received[-1] - measured) <= step_limit() + 1e-12)


def test_emergency_stop_reaches_a_backend_that_has_its_own():
    class StoppableBackend(RecordingBackend):
        stops = clears = 0

        def emergency_stop(self):
            self.stops += 1

        def clear_emergency_stop(self):
            self.clears += 1

    backend = StoppableBackend()
    robot = SafeRobot(backend)
    robot.emergency_stop()
    robot.emergency_stop()
    robot.clear_emergency_stop()
    assert (backend.stops, backend.clears, robot.counters["emergency_stops"]) == (1, 1, 1)


def test_measured_nan_never_becomes_a_target():
    backend = RecordingBackend(np.full(N, np.nan))
    robot = SafeRobot(backend)
    robot.emergency_stop()
    assert np.all(np.isfinite(backend.received[-1]))


def test_tighter_limits_restrict_the_run_and_must_match_the_joints():
    tight = JointLimits(JOINT_NAMES, np.full(N, -0.1), np.full(N, 0.1), np.full(N, 1.0))
    backend = RecordingBackend()
    log = execute(SafeRobot(backend, tight), np.ones((50, N)))
    assert np.all(np.abs(log.q) <= 0.1 + 1e-12)
    with pytest.raises(ValueError, match="joint_names"):
        SafeRobot(backend, JointLimits.for_joints(JOINT_NAMES[:3]))


def test_context_manager_closes_the_backend():
    backend = RecordingBackend()
    with SafeRobot(backend) as robot:
        robot.command(np.zeros(N))
    assert backend.closed


def test_execute_logs_what_the_safety_layer_let_through():
    plan = np.zeros((3, N))
    plan[1, 3] = 10.0
    backend = RecordingBackend()
    log = execute(SafeRobot(backend), plan)
    np.testing.assert_array_equal(log.q_cmd, backend.received)
    assert log.q_cmd[1, 3] == pytest.approx(step_limit()[3])  # slowed, not the 10 rad asked
    raw = execute(RecordingBackend(), plan)
    np.testing.assert_array_equal(raw.q_cmd, plan)
