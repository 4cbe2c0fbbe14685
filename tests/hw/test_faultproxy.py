"""The link on a bad network: host → fault-injecting UDP proxy → bridge → emulated HOAP-2."""

from __future__ import annotations

import socket
import time

import numpy as np

from hw.bridge import BridgeServer
from hw.faultproxy import FaultProxy, Faults
from hw.hoap2 import Hoap2Robot
from hw.protocol import BRIDGE_REJECTIONS, PACKET_REJECTIONS, Mode, Status
from hw.robot import execute
from hw.safety import SafeRobot

BAD_NETWORK = Faults(loss=0.1, duplicate=0.05, delay=0.002, jitter=0.004, garbage=0.05)
DAMAGE = ("oversized", "malformed", "bad_version", "bad_checksum", "bad_length", "unknown_type")


def wild_plan(home, periods, rng):
    """(T, 25) targets that no servo should ever get as they are: out of range and too fast."""
    swing = 0.3 * np.sin(np.linspace(0, 4 * np.pi, periods))[:, None] * (np.arange(25) < 12)
    plan = home + swing
    jumps = rng.choice(periods, periods // 10, replace=False)
    plan[jumps] += rng.uniform(-4, 4, (len(jumps), 25))
    return plan


def test_the_proxy_damages_traffic_as_configured():
    echo = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    echo.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    echo.bind(("127.0.0.1", 0))
    echo.settimeout(0.2)
    faults = Faults(loss=0.3, duplicate=0.2, garbage=0.1)
    with FaultProxy(echo.getsockname(), to_server=faults, seed=1) as proxy:
        client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i in range(1000):
            client.sendto(i.to_bytes(4, "little"), proxy.address)
            if i % 50 == 0:
                time.sleep(0.002)
        received = []
        try:
            while True:
                received.append(echo.recv(65536))
        except TimeoutError:
            pass
        client.close()
    echo.close()
    counts = proxy.counters["to_server"]
    assert counts["received"] == 1000
    assert 230 < counts["dropped"] < 370 and counts["duplicated"] > 80 and counts["garbage"] > 50
    assert len(received) == counts["sent"] == (1000 - counts["dropped"] + counts["duplicated"]
                                               + counts["garbage"])


def test_bad_network_never_lets_an_unsafe_target_through_and_every_datagram_is_counted(
        bridge, emulated, fast, wait_until, assert_servo_targets_safe):
    rng = np.random.default_rng(7)
    plan = wild_plan(emulated.safe_pose, 160, rng)
    with FaultProxy(bridge.address, BAD_NETWORK, BAD_NETWORK, seed=2) as proxy:
        # No host-side safety layer here: the bridge alone must keep the servos safe.
        robot = Hoap2Robot(*proxy.address, pacing="lockstep", ack_timeout=0.03)
        with robot:
            execute(robot, plan[:80])
            time.sleep(2 * fast.watchdog_timeout)  # the planner stalls
            stalled = robot.report
            log = execute(robot, plan[80:])
        assert Status.WATCHDOG_HOLD in stalled.status and stalled.mode is Mode.TRACK
        assert bridge.counters["watchdog_holds"] >= 1 and bridge.counters["watchdog_ramps"] == 0
        to_bridge = proxy.counters["to_server"]
        assert wait_until(lambda: bridge.counters["received"] == to_bridge["sent"])
    counters = bridge.counters
    assert counters["accepted"] + sum(counters[r] for r in BRIDGE_REJECTIONS) \
        == counters["received"]
    assert sum(counters[r] for r in DAMAGE) == to_bridge["garbage"]
    assert counters["duplicate"] + counters["out_of_order"] + counters["stale"] \
        >= to_bridge["duplicated"] > 0
    host = robot.counters
    assert host["accepted"] + sum(host[r] for r in PACKET_REJECTIONS) == host["received"]
    assert 0 < sum(host[r] for r in DAMAGE) <= proxy.counters["to_client"]["garbage"]
    assert_servo_targets_safe(emulated)
    assert counters["position_clamps"] > 0 and counters["velocity_clamps"] > 0
    assert np.all(np.isfinite(log.q))


def test_a_bridge_restart_mid_run_on_a_bad_network(emulated, fast, wait_until,
                                                   assert_servo_targets_safe):
    rng = np.random.default_rng(8)
    plan = wild_plan(emulated.safe_pose, 120, rng)
    first = BridgeServer(emulated, config=fast).start()
    port = first.address[1]
    with FaultProxy(("127.0.0.1", port), BAD_NETWORK, BAD_NETWORK, seed=3) as proxy:
        backend = Hoap2Robot(*proxy.address, pacing="lockstep", ack_timeout=0.03)
        with SafeRobot(backend) as robot:
            execute(robot, plan[:60])
            first.stop()
            execute(robot, plan[60:75])  # into the void: nothing answers
            second = BridgeServer(emulated, port=port, config=fast).start()
            assert wait_until(lambda: backend.connected and backend.report.mode is Mode.TRACK)
            execute(robot, plan[75:])
            second_accepted = second.counters["accepted"]
            proxy.set_faults("to_server", Faults())  # the network heals: tracking is exact again
            proxy.set_faults("to_client", Faults())
            final = emulated.limits.clip(emulated.safe_pose + 0.02)
            execute(robot, np.tile(final, (80, 1)))
        second.stop()
    assert backend.counters["bridge_sessions"] == 2 and backend.counters["reconnect_attempts"] > 0
    assert second_accepted > 20
    for server in (first, second):
        c = server.counters
        assert c["accepted"] + sum(c[r] for r in BRIDGE_REJECTIONS) == c["received"]
    assert_servo_targets_safe(emulated)
    np.testing.assert_array_equal(emulated.written_targets[-1], final)
