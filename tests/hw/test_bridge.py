"""The bridge's own safety, over real loopback sockets, in front of the real MuJoCo emulation."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from hw.bridge import BridgeConfig, BridgeServer, main
from hw.hoap2 import Hoap2Robot
from hw.protocol import (
    BRIDGE_REJECTIONS,
    MAX_DATAGRAM,
    Mode,
    PacketType,
    Status,
    command_payload,
    encode,
    joint_count_payload,
    mode_payload,
)
from sim.bridge_adapter import SimulationAdapter

N = 25
DAMAGE = ("oversized", "malformed", "bad_version", "bad_checksum", "bad_length", "unknown_type")


def armed(raw_host, **kwargs):
    host = raw_host(**kwargs)
    host.send(PacketType.CONNECT, joint_count_payload(N))
    host.frame()
    host.send(PacketType.SET_MODE, mode_payload(Mode.TRACK))
    assert host.frame().mode is Mode.TRACK
    return host


def accounted(counters):
    return counters["accepted"] + sum(counters[r] for r in BRIDGE_REJECTIONS)


def test_garbage_never_crashes_the_bridge_and_each_datagram_is_counted(bridge, raw_host, emulated,
                                                                        wait_until):
    host = armed(raw_host)
    rng = np.random.default_rng(3)
    good = encode(PacketType.COMMAND, host.session, 99, time.monotonic_ns(),
                  command_payload(emulated.safe_pose))
    for i in range(300):
        data = rng.bytes(int(rng.integers(0, 700))) if i % 3 else \
            bytes(b ^ (1 if j == i % len(good) else 0) for j, b in enumerate(good))
        host.socket.send(data)
    host.socket.send(bytes(MAX_DATAGRAM + 500))
    assert wait_until(lambda: bridge.counters["received"] == 303), bridge.counters
    counters = bridge.counters
    assert sum(counters[r] for r in DAMAGE) == 301
    assert counters["oversized"] == 1
    assert accounted(counters) == counters["received"]
    # nothing was acted on: the only servo targets are the watchdog's holds of the start pose
    assert all(np.array_equal(t, emulated.safe_pose) for t in emulated.written_targets)
    assert host.send(PacketType.HEARTBEAT) and host.frames(0.05)  # and it still answers


def test_unsafe_and_unarmed_commands_are_refused(bridge, raw_host, emulated):
    host = raw_host()
    host.send(PacketType.COMMAND, command_payload(emulated.safe_pose))  # before CONNECT
    host.send(PacketType.CONNECT, joint_count_payload(N))
    host.send(PacketType.COMMAND, command_payload(emulated.safe_pose))  # still in HOLD
    host.send(PacketType.SET_MODE, mode_payload(Mode.TRACK))
    nan = emulated.safe_pose.copy()
    nan[4] = np.nan
    host.send(PacketType.COMMAND, command_payload(nan))
    host.send(PacketType.COMMAND, command_payload(np.zeros(N + 1)))
    host.frames(0.1)
    counters = bridge.counters
    assert (counters["wrong_session"], counters["refused_mode"], counters["unsafe_command"]) == \
        (1, 1, 2)
    # only the watchdog's holds of the start pose reached the servos
    assert all(np.array_equal(t, emulated.safe_pose) for t in emulated.written_targets)


def test_commands_are_clamped_and_slowed_on_the_robot_side(bridge, raw_host, emulated,
                                                           assert_servo_targets_safe):
    host = armed(raw_host)
    wild = emulated.safe_pose + 3.0  # far out of range and far too fast
    for _ in range(60):  # 60 ticks of 0.05 rad: enough to get anywhere in range
        host.send(PacketType.COMMAND, command_payload(wild))
        host.frame()
    assert_servo_targets_safe(emulated)
    np.testing.assert_allclose(emulated.written_targets[-1], emulated.limits.clip(wild))
    assert bridge.counters["position_clamps"] == 60 and bridge.counters["velocity_clamps"] > 0


def test_duplicates_reordered_and_stale_commands_are_not_acted_on(bridge, raw_host, emulated):
    host = armed(raw_host)
    q = emulated.safe_pose
    host.send(PacketType.COMMAND, command_payload(q), seq=10)
    host.send(PacketType.COMMAND, command_payload(q + 0.01), seq=10)  # duplicate
    host.send(PacketType.COMMAND, command_payload(q + 0.02), seq=9)  # out of order
    host.send(PacketType.COMMAND, command_payload(q + 0.03), seq=11,
              stamp_ns=time.monotonic_ns() - 200_000_000)  # 200 ms old
    host.frames(0.05)
    c = bridge.counters
    assert (c["duplicate"], c["out_of_order"], c["stale"]) == (1, 1, 1)
    assert all(np.array_equal(t, q) for t in emulated.written_targets)  # q, then holds of it


def test_watchdog_holds_then_ramps_to_the_safe_pose(bridge, raw_host, emulated, fast,
                                                    assert_servo_targets_safe):
    host = armed(raw_host)
    away = emulated.limits.clip(emulated.safe_pose + 0.2)
    for _ in range(10):
        host.send(PacketType.COMMAND, command_payload(away))
        host.frame()
    commanded = len(emulated.written_targets)
    reached = emulated.written_targets[-1].copy()
    statuses = []
    start = time.monotonic()
    while time.monotonic() - start < 0.8:
        host.send(PacketType.HEARTBEAT)  # alive, but no command: heartbeats don't feed it
        statuses += [(time.monotonic() - start, r.status) for r in host.frames(0.01)]
    held = [t for t, s in statuses if Status.WATCHDOG_HOLD in s]
    ramped = [t for t, s in statuses if Status.WATCHDOG_RAMP in s]
    assert held and fast.watchdog_timeout - 0.01 <= held[0] < fast.ramp_after
    assert ramped and fast.ramp_after - 0.01 <= ramped[0] < fast.ramp_after + 0.2
    assert bridge.counters["watchdog_holds"] == bridge.counters["watchdog_ramps"] == 1
    targets = np.array(emulated.written_targets)
    # while holding, the target stays; then it ramps at ramp_velocity towards the safe pose
    hold_ticks = targets[commanded:commanded + 5]
    assert np.all(hold_ticks == reached)
    ramp_steps = np.abs(np.diff(targets[commanded:], axis=0))
    assert np.all(ramp_steps <= fast.ramp_velocity * emulated.servo_period + 1e-12)
    assert np.abs(targets[-1] - emulated.safe_pose).max() < np.abs(reached -
                                                                    emulated.safe_pose).max()
    host.send(PacketType.COMMAND, command_payload(away))  # a command resumes tracking
    assert Status.WATCHDOG_RAMP not in host.frames(0.02)[-1].status
    assert_servo_targets_safe(emulated)


def test_emergency_stop_latches_until_cleared(bridge, raw_host, emulated,
                                              assert_servo_targets_safe, caplog):
    host = armed(raw_host)
    for _ in range(5):
        host.send(PacketType.COMMAND, command_payload(emulated.safe_pose + 0.05))
        host.frame()
    host.send(PacketType.ESTOP)
    stopped = len(emulated.written_targets)
    measured = emulated.limits.clip(host.frame().frame.q)
    time.sleep(0.1)
    for _ in range(3):
        host.send(PacketType.COMMAND, command_payload(emulated.safe_pose))
        host.send(PacketType.SET_MODE, mode_payload(Mode.TRACK))
    reports = host.frames(0.05)
    assert all(Status.ESTOP in r.status for r in reports)
    assert bridge.counters["refused_estop"] == 6
    # the servos held the pose measured at the stop, on the wall clock (the world keeps going)
    after_stop = np.array(emulated.written_targets[stopped:])
    assert len(after_stop) >= 5
    np.testing.assert_allclose(after_stop[-1], measured)
    host.send(PacketType.CLEAR_ESTOP)
    report = host.frames(0.02)[-1]
    assert Status.ESTOP not in report.status and report.mode is Mode.HOLD
    host.send(PacketType.SET_MODE, mode_payload(Mode.TRACK))
    assert host.frames(0.02)[-1].mode is Mode.TRACK
    assert_servo_targets_safe(emulated)
    # the bridge's log: when the stop latched and was released, on the robot's clock
    logged = [r.getMessage() for r in caplog.records if r.name == "hw.bridge"]
    assert len(logged) == 2 and logged[0].startswith("emergency stop latched at robot time ")
    assert logged[1].startswith("emergency stop released at robot time ")


def test_a_second_host_cannot_take_over_an_active_one(bridge, raw_host, fast):
    first = armed(raw_host, session=1)
    second = raw_host(session=2)
    second.send(PacketType.CONNECT, joint_count_payload(N))
    first.send(PacketType.HEARTBEAT)
    assert first.frame().host_session == 1
    assert bridge.counters["wrong_session"] == 1
    time.sleep(fast.watchdog_timeout + 0.05)  # the first host has gone quiet
    second.send(PacketType.CONNECT, joint_count_payload(N))
    assert second.frame().host_session == 2


def test_connect_with_the_wrong_joint_count_is_refused(bridge, raw_host):
    host = raw_host()
    host.send(PacketType.CONNECT, joint_count_payload(20))
    assert host.frames(0.03) == []
    assert bridge.counters["bad_length"] == 1


def test_config_is_checked():
    with pytest.raises(ValueError, match="ramp_after"):
        BridgeConfig(watchdog_timeout=1.0, ramp_after=0.5)


@pytest.mark.parametrize("robot", ["sim", "sim-gap:1"])
def test_command_line_bridge_runs_the_emulation_and_stops_by_itself(robot):
    process = subprocess.Popen(
        [sys.executable, "-m", "hw.bridge", "--emulated", "--robot", robot, "--port", "0",
         "--duration", "20"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()
        assert "listening on 127.0.0.1:" in line, process.stderr.read()
        port = int(line.split("127.0.0.1:")[1].split(",")[0])
        with Hoap2Robot("127.0.0.1", port, pacing="lockstep") as robot_link:
            start = robot_link.read()
            for _ in range(10):
                robot_link.command(robot_link.read().q)
                robot_link.sync()
            frame = robot_link.read()
            assert frame.time == pytest.approx(start.time + 0.1)
            assert frame.foot_forces.sum() > 50  # standing: its weight on the sole sensors
            # A perturbed robot stands in for the physical one, which knows no trunk pose.
            assert np.isfinite(frame.base_pose).all() == (robot == "sim")
    finally:
        process.terminate()
        out, err = process.communicate(timeout=10)
    assert process.returncode == 0, err
    assert '"accepted"' in out


def test_command_line_rejects_bad_arguments():
    result = subprocess.run([sys.executable, "-m", "hw.bridge", "--vendor", "no.such:Thing"],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 1 and "no.such:Thing" in result.stderr  # bad input
    result = subprocess.run([sys.executable, "-m", "hw.bridge", "--emulated", "--robot", "gap:1"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and "robot 'gap:1'" in result.stderr  # bad input (sim parses it)
    assert "sim-gap:SEED" in result.stderr  # the choices
    usage = subprocess.run([sys.executable, "-m", "hw.bridge", "--port", "many"],
                           capture_output=True, text=True, timeout=30)
    assert usage.returncode == 2 and "--port" in usage.stderr  # argparse's usage status


def test_ctrl_c_stops_the_bridge_with_status_130_and_sigterm_with_0():
    for stop, status in ((signal.SIGINT, 130), (signal.SIGTERM, 0)):
        bridge = subprocess.Popen([sys.executable, "-m", "hw.bridge", "--emulated", "--port", "0"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert "listening on" in bridge.stdout.readline()
        bridge.send_signal(stop)
        out, err = bridge.communicate(timeout=30)
        assert bridge.returncode == status and "stopped; counters" in out, err


def test_bridge_restart_finds_the_servos_where_they_were(emulated, fast):
    with BridgeServer(emulated, config=fast) as first:
        port = first.address[1]
        with Hoap2Robot("127.0.0.1", port, pacing="lockstep") as robot:
            for _ in range(5):
                robot.command(emulated.safe_pose + 0.04)
                robot.sync()
    held = emulated.servo_targets()
    second = BridgeServer(emulated, port=port, config=fast)
    np.testing.assert_array_equal(second._target, held)
    second.stop()


def test_reset_on_connect_gives_each_new_host_the_robot_at_home(fast):
    """The emulated operator: a new host session finds the robot reset, and the bridge tracks
    from the reset pose, not from where the last host left the servos."""
    adapter = SimulationAdapter(reset_settle=0.1)
    adapter.open()
    with BridgeServer(adapter, config=fast) as bridge:
        with Hoap2Robot(*bridge.address, pacing="lockstep") as robot:
            for _ in range(20):
                robot.command(adapter.safe_pose + 0.04)
                robot.sync()
        assert robot.report.frame.time > 0.15
        time.sleep(fast.watchdog_timeout * 1.5)  # the last host has gone quiet
        with Hoap2Robot(*bridge.address, pacing="lockstep") as robot:
            assert robot.report.frame.time < 0.05  # the clock restarted at the reset
            np.testing.assert_allclose(bridge._target, adapter.limits.clip(adapter.read().q))
            np.testing.assert_allclose(bridge._target, adapter.safe_pose, atol=0.02)
    assert adapter.resets == 2
    usage = subprocess.run([sys.executable, "-m", "hw.bridge", "--vendor", "a:B",
                            "--reset-on-connect"], capture_output=True, text=True, timeout=30)
    assert usage.returncode == 2 and "--emulated" in usage.stderr


def test_help_names_the_console_script(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.startswith("usage: hoap2-bridge ")
