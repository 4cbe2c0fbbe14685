"""The host backend end to end: Hoap2Robot → UDP loopback → bridge → emulated HOAP-2 (MuJoCo)."""

from __future__ import annotations

import time

import numpy as np
import pytest

import sim
from hw.bridge import BridgeServer
from hw.exceptions import EmergencyStopError, NonFiniteCommandError, RobotConnectionError
from hw.hoap2 import Hoap2Robot
from hw.protocol import Mode, Status
from hw.robot import Robot, execute
from hw.safety import SafeRobot

TOLERANCE = 1e-9  # the link carries float64 and the emulation runs in lockstep: logs agree


def swaying_plan(home, periods=150):
    """(T, 25) targets: the legs swing around the home pose, with a jump the limits must catch."""
    phase = np.sin(np.linspace(0, 3 * np.pi, periods))[:, None]
    plan = home + 0.15 * phase * (np.arange(25) < 12)
    plan[periods // 3] += 1.0  # too fast for one period: the safety layers slow it down
    return plan


def test_a_plan_through_the_bridge_logs_what_the_direct_backend_logs(bridge, emulated):
    plan = swaying_plan(emulated.safe_pose)
    direct_log = execute(SafeRobot(sim.MujocoRobot(sim.Simulation())), plan)
    host_robot = Hoap2Robot(*bridge.address, pacing="lockstep")
    assert isinstance(host_robot, Robot)
    with SafeRobot(host_robot) as robot:
        bridge_log = execute(robot, plan)
    for field in ("time", "q", "gyro", "accel", "foot_forces", "base_pose"):
        np.testing.assert_allclose(getattr(bridge_log, field), getattr(direct_log, field),
                                   atol=TOLERANCE, rtol=0, err_msg=field)
    assert host_robot.counters["ack_timeouts"] == 0
    assert len(host_robot.round_trips()) == len(plan)


def test_connect_fails_clearly_when_no_bridge_answers():
    robot = Hoap2Robot("127.0.0.1", 9, connect_timeout=0.2)
    with pytest.raises(RobotConnectionError, match=r"127\.0\.0\.1:9"):
        robot.connect()
    with pytest.raises(RobotConnectionError, match="not connected"):
        robot.command(np.zeros(25))


def test_a_failed_connect_leaves_nothing_open_and_can_be_retried(bridge):
    # ".invalid" never resolves (RFC 6761), and fails locally without a network.
    robot = Hoap2Robot("nonexistent.invalid", bridge.address[1], connect_timeout=0.2)
    for _ in range(2):  # the second attempt tries again instead of claiming success
        with pytest.raises(RobotConnectionError, match=r"nonexistent\.invalid:.*cannot open"):
            robot.connect()
        assert robot._socket is None and robot._thread is None
    robot.close()
    robot.close()
    with pytest.raises(RobotConnectionError, match="not connected"):
        robot.command(np.zeros(25))
    robot.address = bridge.address  # the same object connects once the address is right
    with robot:
        assert robot.report.mode is Mode.TRACK


def test_a_timed_out_connect_stops_its_receiver():
    robot = Hoap2Robot("127.0.0.1", 9, connect_timeout=0.1)
    for _ in range(2):
        with pytest.raises(RobotConnectionError, match="no answer to CONNECT"):
            robot.connect()
        assert robot._socket is None and robot._thread is None
    robot.close()


def test_only_encodable_commands_are_sent(bridge):
    with Hoap2Robot(*bridge.address, pacing="lockstep") as robot:
        with pytest.raises(NonFiniteCommandError):
            robot.command(np.full(25, np.inf))
        assert robot.counters["sent"] >= 2 and bridge.counters["unsafe_command"] == 0


def test_emergency_stop_latches_on_both_sides(bridge, emulated):
    with SafeRobot(Hoap2Robot(*bridge.address, pacing="lockstep")) as robot:
        for q in swaying_plan(emulated.safe_pose, 20):
            robot.command(q)
            robot.sync()
        robot.emergency_stop()
        assert Status.ESTOP in robot.backend.report.status
        with pytest.raises(EmergencyStopError):
            robot.command(emulated.safe_pose)
        robot.clear_emergency_stop()
        assert robot.backend.report.mode is Mode.TRACK
        robot.command(emulated.safe_pose)
        robot.sync()
    assert bridge.counters["refused_estop"] == 0  # the host layer refused first


def test_real_time_pacing_keeps_the_command_period(bridge, emulated):
    with Hoap2Robot(*bridge.address, command_period=0.005) as robot:
        start = time.monotonic()
        for _ in range(60):
            robot.command(emulated.safe_pose)
            robot.sync()
        elapsed = time.monotonic() - start
    assert 0.3 - 0.005 <= elapsed < 0.3 * 1.5


def test_reads_fail_once_the_link_is_gone(emulated, fast):
    server = BridgeServer(emulated, config=fast).start()
    robot = Hoap2Robot(*server.address, link_timeout=0.2).connect()
    robot.read()
    server.stop()
    time.sleep(0.3)
    with pytest.raises(RobotConnectionError, match="no sensor frame"):
        robot.read()
    robot.close()


def test_the_host_reconnects_to_a_restarted_bridge(emulated, fast, wait_until):
    server = BridgeServer(emulated, config=fast).start()
    port = server.address[1]
    with Hoap2Robot("127.0.0.1", port, pacing="lockstep", ack_timeout=0.02) as robot:
        robot.command(emulated.safe_pose)
        robot.sync()
        server.stop()
        time.sleep(0.2)
        server = BridgeServer(emulated, port=port, config=fast).start()
        assert wait_until(lambda: robot.report.mode is Mode.TRACK
                          and robot.counters["bridge_sessions"] == 2)
        target = emulated.limits.clip(emulated.safe_pose + 0.03)
        robot.command(target)
        robot.sync()
        np.testing.assert_array_equal(emulated.written_targets[-1], target)
        assert robot.counters["reconnect_attempts"] >= 1
    server.stop()


def test_a_latched_bridge_is_refused_at_connect_unless_the_host_releases_it(bridge, emulated,
                                                                           wait_until):
    """An e-stop left latched by an earlier host: the next one is told at once, and tracks
    only after releasing it explicitly (the operator has made the robot safe)."""
    with Hoap2Robot(*bridge.address, pacing="lockstep") as robot:
        robot.emergency_stop()
    assert wait_until(lambda: time.monotonic() - bridge._last_packet_ns / 1e9 > 0.06)
    started = time.monotonic()
    with pytest.raises(EmergencyStopError, match="emergency stop is latched"):
        Hoap2Robot(*bridge.address, pacing="lockstep").connect()
    assert time.monotonic() - started < 1.0  # told, not timed out (connect_timeout 2 s)
    assert Status.ESTOP in bridge.status
    with Hoap2Robot(*bridge.address, pacing="lockstep").connect(release_estop=True) as robot:
        assert Status.ESTOP not in robot.report.status and robot.report.mode is Mode.TRACK
        robot.command(emulated.safe_pose)
        robot.sync()
    assert bridge.counters["refused_estop"] == 0
