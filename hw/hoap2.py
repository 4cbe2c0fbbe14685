"""The host side of the bridge: ``Hoap2Robot``, a ``Robot`` whose servos are across a UDP link.

``Hoap2Robot(host, port)`` talks to ``python -m hw.bridge`` on the robot's control PC (or on an
emulation). ``command`` only sends; a background thread receives SENSORS frames (``read``
returns the newest), sends heartbeats while the caller is quiet, and reconnects when frames stop
(a bridge restart, a cable pulled and put back). Put ``hw.safety.SafeRobot`` in front of it:
this class only refuses what can't be encoded (wrong size, NaN, inf); limits are the safety
layer's job here and the bridge's on the robot.

pacing: "realtime" — ``sync`` waits for the wall-clock end of the command period (the physical
    robot runs on its own clock); "lockstep" — ``sync`` waits until the bridge has handled the
    last command (an emulated robot advances one period per command), at most ``ack_timeout``.
"""

from __future__ import annotations

import secrets
import select
import socket
import threading
import time
from collections import deque

import numpy as np

from hoap2_description.joints import JOINT_NAMES
from hoap2_description.sensors import SensorFrame
from hw.exceptions import EmergencyStopError, PacketError, RobotConnectionError
from hw.limits import JointLimits
from hw.protocol import (
    PACKET_REJECTIONS,
    SOCKET_BUFFER,
    Mode,
    PacketType,
    SensorReport,
    SequenceFilter,
    Status,
    command_payload,
    decode,
    encode,
    joint_count_payload,
    mode_payload,
)

HOST_COUNTERS = ("received", "accepted", *PACKET_REJECTIONS, "sent", "send_errors",
                 "reconnect_attempts", "bridge_sessions", "ack_timeouts", "overruns")
RECEIVE_BUFFER = 65536
POLL = 0.002  # s: the receiver thread's longest sleep


class Hoap2Robot:
    """The HOAP-2 behind ``python -m hw.bridge`` at ``host``:``port``.

    command_period: s between commands (the planner's period, e.g. 0.01).
    connect_timeout: s to wait for the bridge in ``connect`` and for acknowledgements of
        ``emergency_stop`` / ``clear_emergency_stop``.
    link_timeout: ``read`` raises ``RobotConnectionError`` when the newest frame is older.
    heartbeat_period: s of silence after which a HEARTBEAT goes out.
    reconnect_after: s without frames after which CONNECT is sent again (repeatedly).
    max_age: s; older frames are stale (see ``hw.protocol.SequenceFilter``).
    """

    joint_names = JOINT_NAMES

    def __init__(self, host: str, port: int, command_period: float = 0.01,
                 pacing: str = "realtime", connect_timeout: float = 2.0,
                 link_timeout: float = 1.0, heartbeat_period: float = 0.02,
                 reconnect_after: float = 0.1, max_age: float = 0.1, ack_timeout: float = 0.1):
        if pacing not in ("realtime", "lockstep"):
            raise ValueError(f"pacing: expected 'realtime' or 'lockstep', got {pacing!r}")
        self.address = (host, port)
        self.command_period = command_period
        self.pacing = pacing
        self.connect_timeout = connect_timeout
        self.link_timeout = link_timeout
        self.heartbeat_period = heartbeat_period
        self.reconnect_after = reconnect_after
        self.max_age = max_age
        self.ack_timeout = ack_timeout
        self.limits = JointLimits.for_joints(self.joint_names)
        self.session = secrets.randbits(32) or 1
        self.counters = dict.fromkeys(HOST_COUNTERS, 0)
        self._socket: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._changed = threading.Condition()
        self._send_lock = threading.Lock()
        self._seq = 0
        self._last_send = 0.0
        self._pending = 0
        self._sent_at: dict[int, float] = {}
        self._round_trips: deque[float] = deque(maxlen=100_000)
        self._report: SensorReport | None = None
        self._report_time = 0.0
        self._bridge_session: int | None = None
        self._filter: SequenceFilter | None = None
        self._want_estop = False
        self._armed = False
        self._last_recovery = 0.0
        self._deadline: float | None = None

    # -- connection -------------------------------------------------------------------------

    def connect(self, release_estop: bool = False) -> Hoap2Robot:
        """Bind the bridge to this host and switch it to TRACK; ``RobotConnectionError`` if the
        bridge does not answer within ``connect_timeout``. A bridge whose emergency stop is
        latched (by an earlier host) is released first with ``release_estop`` (the operator has
        made the robot safe), else ``EmergencyStopError``."""
        if self._socket is not None:
            return self
        try:
            self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, SOCKET_BUFFER)
            self._socket.connect(self.address)  # UDP: resolves the name and binds, sends nothing
            self._socket.setblocking(False)
            self._stop.clear()
            receiver = threading.Thread(target=self._receive_loop, name="hw-hoap2", daemon=True)
            receiver.start()
            self._thread = receiver
            self._exchange(PacketType.CONNECT, joint_count_payload(len(self.joint_names)),
                           lambda report: True, "CONNECT")
            if Status.ESTOP in self.report.status:
                if not release_estop:
                    raise EmergencyStopError(
                        f"Hoap2Robot {self._where}: the bridge's emergency stop is latched; "
                        "make the robot safe, then connect(release_estop=True)")
                self._exchange(PacketType.CLEAR_ESTOP, b"",
                               lambda r: Status.ESTOP not in r.status, "CLEAR_ESTOP")
            self._exchange(PacketType.SET_MODE, mode_payload(Mode.TRACK),
                           lambda report: report.mode is Mode.TRACK, "SET_MODE TRACK")
        except BaseException as exc:  # also an interrupt while waiting: nothing stays half-open
            self.close()
            if isinstance(exc, OSError) and not isinstance(exc, RobotConnectionError):
                raise RobotConnectionError(
                    f"Hoap2Robot {self._where}: cannot open the link ({exc})") from exc
            raise
        self._armed = True
        self._deadline = None
        return self

    def close(self) -> None:
        """Ask the bridge to hold (best effort), stop the receiver, close the socket. Safe to
        call again, and after a ``connect`` that failed part-way."""
        if self._socket is None:
            return
        self._armed = False
        if self._thread is not None:  # the socket is connected: the HOLD can go out
            self._send(PacketType.SET_MODE, mode_payload(Mode.HOLD))
            self._stop.set()
            self._thread.join()
            self._thread = None
        self._socket.close()
        self._socket = None

    def __enter__(self) -> Hoap2Robot:
        return self.connect()

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- the Robot protocol -----------------------------------------------------------------

    def command(self, q_target) -> None:
        """Send (25,) joint targets, rad (refused here only if not encodable: size, NaN, inf)."""
        q = self.limits.validate(q_target)
        if self._socket is None:
            raise RobotConnectionError(f"Hoap2Robot {self._where}: not connected")
        self._pending = self._send(PacketType.COMMAND, command_payload(q), timed=True)

    def sync(self) -> None:
        if self.pacing == "lockstep":
            if not self._wait(lambda report: report.ack_seq >= self._pending, self.ack_timeout):
                self.counters["ack_timeouts"] += 1
            return
        now = time.monotonic()
        if self._deadline is None:  # the first period starts now
            self._deadline = now
        self._deadline += self.command_period
        remaining = self._deadline - now
        if remaining > 0:
            time.sleep(remaining)
        elif remaining < -self.command_period:  # fell a period behind: start afresh from now
            self.counters["overruns"] += 1
            self._deadline = now

    def read(self) -> SensorFrame:
        """The newest SENSORS frame's readings; raises if none came within ``link_timeout``."""
        with self._changed:
            report, age = self._report, time.monotonic() - self._report_time
        if report is None or age > self.link_timeout:
            raise RobotConnectionError(f"Hoap2Robot {self._where}: no sensor frame for "
                                       f"{age:.2f} s (link_timeout {self.link_timeout} s)")
        return report.frame

    # -- emergency stop ---------------------------------------------------------------------

    def emergency_stop(self) -> None:
        """Latch the bridge's emergency stop; returns once the bridge reports it latched."""
        self._want_estop = True
        self._exchange(PacketType.ESTOP, b"", lambda r: Status.ESTOP in r.status, "ESTOP")

    def clear_emergency_stop(self) -> None:
        """Release the bridge's emergency stop and switch it back to TRACK."""
        self._want_estop = False  # first, or the receiver would latch it again
        self._exchange(PacketType.CLEAR_ESTOP, b"", lambda r: Status.ESTOP not in r.status,
                       "CLEAR_ESTOP")
        self._exchange(PacketType.SET_MODE, mode_payload(Mode.TRACK),
                       lambda r: r.mode is Mode.TRACK, "SET_MODE TRACK")

    # -- what the bridge reports ------------------------------------------------------------

    @property
    def report(self) -> SensorReport | None:
        """The newest SENSORS frame in full: status, mode, the bridge's counters."""
        with self._changed:
            return self._report

    @property
    def connected(self) -> bool:
        """True while frames arrive (the newest is younger than ``reconnect_after``)."""
        return (self._report is not None
                and time.monotonic() - self._report_time < self.reconnect_after)

    def round_trips(self) -> np.ndarray:
        """(N,) s from sending each command to the first frame acknowledging it."""
        with self._changed:
            return np.array(self._round_trips)

    # -- internals --------------------------------------------------------------------------

    @property
    def _where(self) -> str:
        return f"{self.address[0]}:{self.address[1]}"

    def _send(self, kind: PacketType, payload: bytes, timed: bool = False) -> int:
        """Send one datagram; ``timed``: remember when, to measure its round trip."""
        with self._send_lock:
            self._seq += 1
            stamp_ns = time.monotonic_ns()
            datagram = encode(kind, self.session, self._seq, stamp_ns, payload)
            self._last_send = stamp_ns / 1e9
            if timed:
                with self._changed:
                    self._sent_at[self._seq] = stamp_ns / 1e9
            try:
                self._socket.send(datagram)
                self.counters["sent"] += 1
            except OSError:  # e.g. the bridge's port is closed for now (ICMP unreachable)
                self.counters["send_errors"] += 1
            return self._seq

    def _wait(self, done, timeout: float) -> bool:
        end = time.monotonic() + timeout
        with self._changed:
            while self._report is None or not done(self._report):
                remaining = end - time.monotonic()
                if remaining <= 0:
                    return False
                self._changed.wait(remaining)
            return True

    def _exchange(self, kind: PacketType, payload: bytes, done, what: str) -> None:
        """Send ``kind`` until a frame acknowledging it satisfies ``done`` (UDP may drop it)."""
        end = time.monotonic() + self.connect_timeout
        while time.monotonic() < end:
            seq = self._send(kind, payload)

            def acknowledged(report, seq=seq):
                return (report.host_session == self.session and report.ack_seq >= seq
                        and done(report))

            if self._wait(acknowledged, min(0.05, max(0.0, end - time.monotonic()))):
                return
        raise RobotConnectionError(f"Hoap2Robot {self._where}: no answer to {what} within "
                                   f"{self.connect_timeout} s")

    def _receive_loop(self) -> None:
        while not self._stop.is_set():
            readable, _, _ = select.select([self._socket], [], [], POLL)
            if readable:
                self._drain()
            now = time.monotonic()
            if now - self._last_send > self.heartbeat_period:
                self._send(PacketType.HEARTBEAT, b"")
            if self._armed and now - self._last_recovery > self.reconnect_after:
                self._recover(now)

    def _recover(self, now: float) -> None:
        """Rebind after lost frames, and restore the bridge's state (a restarted one is in HOLD,
        not stopped)."""
        report = self._report
        if report is None or now - self._report_time > self.reconnect_after:
            self.counters["reconnect_attempts"] += 1
            self._send(PacketType.CONNECT, joint_count_payload(len(self.joint_names)))
        elif self._want_estop and Status.ESTOP not in report.status:
            self._send(PacketType.ESTOP, b"")
        elif not self._want_estop and report.mode is Mode.HOLD:
            self._send(PacketType.SET_MODE, mode_payload(Mode.TRACK))
        else:
            return
        self._last_recovery = now

    def _drain(self) -> None:
        while True:
            try:
                data = self._socket.recv(RECEIVE_BUFFER)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # an ICMP error for an earlier datagram: nothing to read
                continue
            self._handle(data, time.monotonic_ns())

    def _handle(self, data: bytes, receive_ns: int) -> None:
        self.counters["received"] += 1
        try:
            packet = decode(data)
            if packet.type is not PacketType.SENSORS:
                raise PacketError("unknown_type", f"{packet.type.name} goes to the bridge")
            report: SensorReport = packet.body
            if report.host_session != self.session:
                raise PacketError("wrong_session", f"frame for host {report.host_session:08x}")
            if len(report.frame.q) != len(self.joint_names):
                raise PacketError("bad_length", f"frame with {len(report.frame.q)} joints")
            if packet.session != self._bridge_session:  # a new (or restarted) bridge
                self._bridge_session = packet.session
                self._filter = SequenceFilter(self.max_age)
                self.counters["bridge_sessions"] += 1
            self._filter.check(packet, receive_ns)
        except PacketError as error:
            self.counters[error.reason] += 1
            return
        self.counters["accepted"] += 1
        with self._changed:
            self._report, self._report_time = report, receive_ns / 1e9
            sent = self._sent_at.pop(report.ack_seq, None)
            if sent is not None:
                self._round_trips.append(receive_ns / 1e9 - sent)
            for seq in [s for s in self._sent_at if s < report.ack_seq]:
                del self._sent_at[seq]
            self._changed.notify_all()
