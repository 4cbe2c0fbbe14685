"""Shared pieces of the hw tests: the emulated robot (``sim.bridge_adapter.SimulationAdapter``,
real MuJoCo), a bridge, a raw UDP host. Tests may import upward; ``hw`` itself never imports sim."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from hw.bridge import BridgeConfig, BridgeServer
from hw.protocol import PacketType, decode, encode
from sim.bridge_adapter import SimulationAdapter

FAST = BridgeConfig(watchdog_timeout=0.05, ramp_after=0.3, ramp_velocity=0.5, max_age=0.05)


@pytest.fixture
def bridge(emulated):
    with BridgeServer(emulated, config=FAST) as server:
        yield server


class RawHost:
    """Hand-made datagrams to a bridge, for the cases a well-behaved host never produces."""

    def __init__(self, address, session=0x1234):
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.connect(address)
        self.socket.settimeout(0.5)
        self.session = session
        self.seq = 0

    def send(self, kind: PacketType, payload: bytes = b"", seq=None, stamp_ns=None,
             session=None) -> int:
        self.seq = self.seq + 1 if seq is None else seq
        self.socket.send(encode(kind, self.session if session is None else session, self.seq,
                                time.monotonic_ns() if stamp_ns is None else stamp_ns, payload))
        return self.seq

    def frame(self, timeout=0.5):
        """The next SENSORS report (fails the test if none comes within ``timeout`` s)."""
        self.socket.settimeout(timeout)
        return decode(self.socket.recv(65536)).body

    def frames(self, duration=0.1):
        """Every SENSORS report received within ``duration`` s."""
        reports, end = [], time.monotonic() + duration
        while (remaining := end - time.monotonic()) > 0:
            self.socket.settimeout(remaining)
            try:
                reports.append(decode(self.socket.recv(65536)).body)
            except TimeoutError:
                break
        return reports

    def close(self):
        self.socket.close()


@pytest.fixture
def raw_host(bridge):
    hosts = []

    def make(**kwargs):
        hosts.append(RawHost(bridge.address, **kwargs))
        return hosts[-1]

    yield make
    for host in hosts:
        host.close()


def _wait_until(condition, timeout=2.0):
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.002)
    return True


def _assert_servo_targets_safe(adapter: SimulationAdapter, limits_tolerance=1e-12):
    """Every target the emulated servos received was in range and within the speed limit."""
    targets = np.array([adapter.safe_pose, *adapter.written_targets])
    limits = adapter.limits
    assert np.all(np.isfinite(targets))
    assert np.all(targets >= limits.lower - limits_tolerance)
    assert np.all(targets <= limits.upper + limits_tolerance)
    steps = np.abs(np.diff(targets, axis=0))
    assert np.all(steps <= limits.velocity * adapter.servo_period + 1e-9)


# Helpers as fixtures: with --import-mode=importlib test modules cannot import conftest.
@pytest.fixture
def wait_until():
    return _wait_until


@pytest.fixture
def assert_servo_targets_safe():
    return _assert_servo_targets_safe


@pytest.fixture
def fast():
    return FAST
