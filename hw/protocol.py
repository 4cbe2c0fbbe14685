"""The bridge's wire format, version 1: little-endian, struct-packed UDP datagrams.

Every datagram is ``header | payload | crc32`` (byte-by-byte layout in ``hw/README.md``):

header, 24 bytes (``HEADER``): magic ``b"H2"``, version u8, type u8, session u32, seq u32,
    stamp_ns u64 (sender's monotonic clock), payload_len u16, reserved u16 (0).
payload: depends on the type (``PacketType``), sizes checked exactly.
crc32: u32, ``zlib.crc32`` of header and payload.

``decode`` turns any bytes into a ``Packet`` or raises ``PacketError`` whose ``reason`` names the
counter the datagram is filed under; it never raises anything else, whatever the bytes.
``SequenceFilter`` then refuses duplicate, out-of-order and stale packets of one session.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from enum import IntEnum, IntFlag

import numpy as np

from hoap2_description.sensors import SensorFrame
from hw.exceptions import PacketError

MAGIC = b"H2"
VERSION = 1
HEADER = struct.Struct("<2sBBIIQHH")
CRC = struct.Struct("<I")
MAX_DATAGRAM = 1024  # bytes; anything longer is refused unread ("oversized")
SOCKET_BUFFER = 1 << 20  # bytes of kernel receive buffer, to absorb bursts (a flood of junk)

JOINT_COUNT = struct.Struct("<H2x")  # n_joints u16, 2 bytes padding
MODE = struct.Struct("<B3x")  # mode u8, 3 bytes padding
SENSOR_HEAD = struct.Struct("<IIHBBd")  # host_session, ack_seq, status, mode, n_joints, time
SENSOR_VALUES = 3 + 3 + 8 + 7  # gyro, accel, foot forces, base pose (after the n joint angles)


class PacketType(IntEnum):
    """What a datagram carries. Host → bridge below 0x80, bridge → host from 0x80."""

    CONNECT = 0x01  # JOINT_COUNT: bind the bridge to this host session
    HEARTBEAT = 0x02  # empty: "still here", answered with a SENSORS frame
    COMMAND = 0x03  # JOINT_COUNT + n × f64: joint targets, rad
    ESTOP = 0x04  # empty: latch the emergency stop
    CLEAR_ESTOP = 0x05  # empty: release it (the bridge then waits in HOLD)
    SET_MODE = 0x06  # MODE: Mode.HOLD or Mode.TRACK
    SENSORS = 0x81  # SENSOR_HEAD + n × f64 q + 21 × f64 + len(BRIDGE_COUNTERS) × u32


class Mode(IntEnum):
    HOLD = 0  # joint targets are refused; the servos hold the last safe target
    TRACK = 1  # joint targets are followed (through the bridge's limits)


class Status(IntFlag):
    """Bits of a SENSORS frame's status word."""

    ESTOP = 1  # emergency stop latched
    WATCHDOG_HOLD = 2  # no valid command within the watchdog timeout: holding
    WATCHDOG_RAMP = 4  # silent past ``ramp_after``: ramping to the safe pose
    POSITION_CLAMPED = 8  # the last target was clamped into the joint limits
    VELOCITY_CLAMPED = 16  # the last target was slowed to the speed limits


# Reasons a datagram is refused; each received datagram lands in exactly one of these or in
# "accepted". Packet-level reasons apply on both sides, the rest on the bridge only.
PACKET_REJECTIONS = ("oversized", "malformed", "bad_version", "bad_checksum", "bad_length",
                     "unknown_type", "wrong_session", "duplicate", "out_of_order", "stale")
BRIDGE_REJECTIONS = (*PACKET_REJECTIONS, "unsafe_command", "refused_estop", "refused_mode")
BRIDGE_COUNTERS = ("received", "accepted", *BRIDGE_REJECTIONS, "position_clamps",
                   "velocity_clamps", "watchdog_holds", "watchdog_ramps", "frames_sent")
COUNTERS = struct.Struct(f"<{len(BRIDGE_COUNTERS)}I")

_EMPTY = frozenset({PacketType.HEARTBEAT, PacketType.ESTOP, PacketType.CLEAR_ESTOP})


@dataclass(frozen=True)
class Packet:
    """A decoded datagram. ``body`` by type: JOINT_COUNT → int, COMMAND → (n,) float array,
    SET_MODE → Mode, SENSORS → SensorReport, empty types → None."""

    type: PacketType
    session: int
    seq: int
    stamp_ns: int
    body: object = None


@dataclass(frozen=True)
class SensorReport:
    """A SENSORS payload: the frame, and the bridge's view of the link.

    host_session: the host session the bridge serves (0: none).
    ack_seq: seq of the last host packet the bridge handled.
    counters: the bridge's ``BRIDGE_COUNTERS`` since it started.
    """

    host_session: int
    ack_seq: int
    status: Status
    mode: Mode
    frame: SensorFrame
    counters: dict[str, int]


def encode(kind: PacketType, session: int, seq: int, stamp_ns: int, payload: bytes = b"") -> bytes:
    """One datagram: header, ``payload`` (already packed for ``kind``) and its CRC32."""
    head = HEADER.pack(MAGIC, VERSION, kind, session, seq, stamp_ns, len(payload), 0)
    body = head + payload
    return body + CRC.pack(zlib.crc32(body))


def joint_count_payload(n_joints: int) -> bytes:
    return JOINT_COUNT.pack(n_joints)


def command_payload(q_target: np.ndarray) -> bytes:
    q = np.ascontiguousarray(q_target, dtype="<f8")
    return JOINT_COUNT.pack(len(q)) + q.tobytes()


def mode_payload(mode: Mode) -> bytes:
    return MODE.pack(mode)


def sensor_payload(host_session: int, ack_seq: int, status: int, mode: Mode,
                   frame: SensorFrame, counters: dict[str, int]) -> bytes:
    values = np.concatenate([frame.q, frame.gyro, frame.accel, frame.foot_forces,
                             frame.base_pose], dtype="<f8")
    return (SENSOR_HEAD.pack(host_session, ack_seq, status, mode, len(frame.q), frame.time)
            + values.tobytes()
            + COUNTERS.pack(*[counters[n] & 0xFFFFFFFF for n in BRIDGE_COUNTERS]))


def decode(data: bytes) -> Packet:
    """Parse and check one datagram; raises ``PacketError`` (never anything else) if it is bad."""
    if len(data) > MAX_DATAGRAM:
        raise PacketError("oversized", f"{len(data)} bytes, at most {MAX_DATAGRAM} allowed")
    if len(data) < HEADER.size + CRC.size:
        raise PacketError("malformed", f"{len(data)} bytes, shorter than header and CRC")
    magic, version, kind, session, seq, stamp_ns, length, _ = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise PacketError("malformed", f"magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise PacketError("bad_version", f"protocol version {version}, expected {VERSION}")
    (crc,) = CRC.unpack_from(data, len(data) - CRC.size)
    if crc != zlib.crc32(data[:-CRC.size]):
        raise PacketError("bad_checksum", "CRC32 does not match")
    payload = data[HEADER.size:-CRC.size]
    if length != len(payload):
        raise PacketError("bad_length", f"header says {length} payload bytes, got {len(payload)}")
    try:
        kind = PacketType(kind)
    except ValueError:
        raise PacketError("unknown_type", f"packet type 0x{kind:02x}") from None
    return Packet(kind, session, seq, stamp_ns, _decode_body(kind, payload))


def _decode_body(kind: PacketType, payload: bytes):
    if kind in _EMPTY:
        _expect_size(kind, payload, 0)
        return None
    if kind is PacketType.SET_MODE:
        _expect_size(kind, payload, MODE.size)
        try:
            return Mode(MODE.unpack(payload)[0])
        except ValueError:
            raise PacketError("malformed", f"SET_MODE: unknown mode {payload[0]}") from None
    if kind is PacketType.SENSORS:
        return _decode_sensors(payload)
    if len(payload) < JOINT_COUNT.size:
        raise PacketError("bad_length", f"{kind.name}: payload of {len(payload)} bytes")
    (n_joints,) = JOINT_COUNT.unpack_from(payload)
    if kind is PacketType.CONNECT:
        _expect_size(kind, payload, JOINT_COUNT.size)
        return n_joints
    _expect_size(kind, payload, JOINT_COUNT.size + 8 * n_joints)
    return np.frombuffer(payload, "<f8", offset=JOINT_COUNT.size).astype(float)


def _decode_sensors(payload: bytes) -> SensorReport:
    if len(payload) < SENSOR_HEAD.size:
        raise PacketError("bad_length", f"SENSORS: payload of {len(payload)} bytes")
    host_session, ack_seq, status, mode, n, time = SENSOR_HEAD.unpack_from(payload)
    n_values = n + SENSOR_VALUES
    _expect_size(PacketType.SENSORS, payload, SENSOR_HEAD.size + 8 * n_values + COUNTERS.size)
    values = np.frombuffer(payload, "<f8", n_values, SENSOR_HEAD.size).astype(float)
    counts = COUNTERS.unpack_from(payload, SENSOR_HEAD.size + 8 * n_values)
    q, gyro, accel = values[:n], values[n:n + 3], values[n + 3:n + 6]
    forces, pose = values[n + 6:n + 14], values[n + 14:]
    try:
        mode = Mode(mode)
    except ValueError:
        raise PacketError("malformed", f"SENSORS: unknown mode {mode}") from None
    return SensorReport(host_session, ack_seq, Status(status & 0x1F), mode,
                        SensorFrame(time, q, gyro, accel, forces, pose),
                        dict(zip(BRIDGE_COUNTERS, counts, strict=True)))


def _expect_size(kind: PacketType, payload: bytes, size: int) -> None:
    if len(payload) != size:
        raise PacketError("bad_length", f"{kind.name}: payload of {len(payload)} bytes, "
                                        f"expected {size}")


class SequenceFilter:
    """Refuses duplicate, out-of-order and stale packets of one sender session.

    Sequence numbers must strictly increase. Age: the two clocks are not synchronised, so the
    filter keeps ``floor``, the smallest one-way offset (receive time − ``stamp_ns``) seen, and
    calls a packet stale when its offset exceeds the floor by more than ``max_age`` s. The floor
    may rise by ``drift`` (s/s) of elapsed time, so that two clocks running at slightly different
    rates (crystals differ by tens of ppm) never make fresh packets look old.
    """

    def __init__(self, max_age: float, drift: float = 200e-6):
        self.max_age_ns = int(max_age * 1e9)
        self.drift = drift
        self.last_seq: int | None = None
        self._floor: int | None = None
        self._last_receive = 0

    def check(self, packet: Packet, receive_ns: int) -> None:
        """Raise ``PacketError`` if ``packet`` (received at ``receive_ns``) must be refused."""
        if self.last_seq is not None:
            if packet.seq == self.last_seq:
                raise PacketError("duplicate", f"seq {packet.seq} seen already")
            if packet.seq < self.last_seq:
                raise PacketError("out_of_order", f"seq {packet.seq} after {self.last_seq}")
        offset = receive_ns - packet.stamp_ns
        if self._floor is None:
            floor = offset
        else:
            floor = min(offset, self._floor + int(self.drift * (receive_ns - self._last_receive)))
        if offset - floor > self.max_age_ns:
            raise PacketError("stale", f"seq {packet.seq} is {(offset - floor) / 1e6:.1f} ms old")
        self._floor, self._last_receive, self.last_seq = floor, receive_ns, packet.seq
