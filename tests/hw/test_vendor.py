"""Tick conversion and the vendor adapter, with an in-process stand-in for the HOAP-2's control PC
(the one part that cannot run here): the bridge and its sockets around it are real."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hoap2_description.joints import JOINT_NAMES
from hw.bridge import BridgeServer
from hw.exceptions import AdapterError
from hw.hoap2 import Hoap2Robot
from hw.protocol import Status
from hw.vendor import HOAP2_SIGNS, TICKS_PER_DEGREE, EncoderScale, VendorAdapter, VendorInterface

N = len(JOINT_NAMES)


class ControlPCStandIn(VendorInterface):
    """Servos that reach their tick targets within one 1 ms tick; a real-time clock."""

    def __init__(self, start_ticks=None):
        self.ticks = np.zeros(N, dtype=np.int64) if start_ticks is None else start_ticks
        self.written: list[np.ndarray] = []
        self.opened = self.closed = False
        self._next = time.monotonic()

    def open(self):
        self.opened = True

    def close(self):
        self.closed = True

    def read_encoders(self):
        return self.ticks.copy()

    def read_gyro(self):
        return np.array([0.01, -0.02, 0.0])

    def read_accelerometer(self):
        return np.array([0.0, 0.0, 9.81])

    def read_foot_forces(self):
        return np.full(8, 8.8)

    def write_servo_targets(self, ticks):
        assert ticks.dtype == np.int64 and ticks.shape == (N,)
        self.written.append(ticks.copy())
        self.ticks = ticks.copy()

    def wait_servo_tick(self):
        self._next += 0.001
        delay = self._next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        return self._next


def test_209_ticks_per_degree_with_the_signs():
    scale = EncoderScale.hoap2()
    q = np.zeros(N)
    q[JOINT_NAMES.index("right_knee")] = np.radians(10)
    q[JOINT_NAMES.index("left_knee")] = np.radians(10)
    ticks = scale.to_ticks(q)
    assert ticks[JOINT_NAMES.index("right_knee")] == 2090
    assert ticks[JOINT_NAMES.index("left_knee")] == -2090  # the left knee counts backwards
    assert TICKS_PER_DEGREE == 209
    assert set(HOAP2_SIGNS) == set(JOINT_NAMES)


def test_ticks_round_trip_within_half_a_tick_and_offsets_shift():
    rng = np.random.default_rng(0)
    offsets = rng.integers(-5000, 5000, N).astype(float)
    scale = EncoderScale.hoap2(offsets)
    q = rng.uniform(-2, 2, N)
    back = scale.to_radians(scale.to_ticks(q))
    assert np.all(np.abs(back - q) <= np.radians(0.5 / 209) + 1e-15)
    np.testing.assert_array_equal(scale.to_ticks(np.zeros(N)), offsets)


def test_bad_scales_and_values_are_refused():
    with pytest.raises(AdapterError, match="signs"):
        EncoderScale(np.array([1, 0]), np.zeros(2))
    with pytest.raises(AdapterError, match="offsets"):
        EncoderScale(np.ones(2), np.zeros(3))
    scale = EncoderScale.hoap2()
    with pytest.raises(AdapterError, match="int32"):
        scale.to_ticks(np.full(N, 1e9))
    with pytest.raises(AdapterError, match="int32"):
        scale.to_ticks(np.full(N, np.nan))
    with pytest.raises(AdapterError, match="25"):
        scale.to_radians(np.zeros(3))


def test_adapter_reads_and_writes_in_si_units():
    vendor = ControlPCStandIn(EncoderScale.hoap2().to_ticks(np.full(N, 0.1)))
    adapter = VendorAdapter(vendor)
    adapter.open()
    assert vendor.opened
    frame = adapter.read()
    np.testing.assert_allclose(frame.q, 0.1, atol=np.radians(0.5 / 209))
    np.testing.assert_allclose(adapter.safe_pose, adapter.limits.clip(frame.q))
    assert frame.foot_forces.shape == (8,) and np.all(np.isnan(frame.base_pose))
    adapter.write(np.full(N, -0.2))
    np.testing.assert_array_equal(vendor.written[-1], EncoderScale.hoap2().to_ticks(
        np.full(N, -0.2)))
    adapter.step()
    assert adapter.read().time > 0
    adapter.close()
    assert vendor.closed


def test_real_time_bridge_interpolates_each_1ms_tick_within_the_speed_limit():
    vendor = ControlPCStandIn()
    adapter = VendorAdapter(vendor)
    adapter.open()
    scale = EncoderScale.hoap2()
    target = adapter.limits.clip(np.full(N, 0.3))
    with BridgeServer(adapter) as server, Hoap2Robot(*server.address) as robot:
        for _ in range(20):
            robot.command(target)
            robot.sync()
        report = robot.report
    assert Status.ESTOP not in report.status
    q = np.array([scale.to_radians(t) for t in vendor.written])
    steps = np.abs(np.diff(q, axis=0))
    # 5 rad/s over 1 ms per servo tick (+ rounding to whole ticks)
    assert np.all(steps <= 5.0 * 0.001 + 2 * np.radians(1 / 209))
    assert len(vendor.written) > 150  # the 1 kHz loop ran through the 0.2 s
    np.testing.assert_allclose(q[-1], target, atol=np.radians(0.5 / 209))
    assert server.counters["velocity_clamps"] > 0


def test_real_time_watchdog_and_emergency_stop_act_on_the_servo_ticks(fast):
    vendor = ControlPCStandIn()
    adapter = VendorAdapter(vendor)
    adapter.open()
    scale = EncoderScale.hoap2()
    away = adapter.limits.clip(np.full(N, 0.2))
    with BridgeServer(adapter, config=fast) as server, Hoap2Robot(*server.address) as robot:
        for _ in range(10):
            robot.command(away)
            robot.sync()
        time.sleep(fast.watchdog_timeout + 0.03)
        assert Status.WATCHDOG_HOLD in robot.report.status
        time.sleep(fast.ramp_after)
        assert Status.WATCHDOG_RAMP in robot.report.status
        ramped = scale.to_radians(vendor.written[-1])
        # the ramp heads for the safe pose (where the robot started) at ramp_velocity
        assert np.abs(ramped).max() < np.abs(away).max()
        robot.command(away)
        robot.sync()
        robot.emergency_stop()
        stopped = len(vendor.written)
        robot.command(away)  # refused by the bridge: the servos stay
        time.sleep(0.05)
        held = np.array(vendor.written[stopped:])
        assert len(held) > 30 and np.all(held == held[0])
        assert server.counters["refused_estop"] == 1
    steps = np.abs(np.diff([scale.to_radians(t) for t in vendor.written], axis=0))
    assert np.all(steps <= 5.0 * 0.001 + 2 * np.radians(1 / 209))
