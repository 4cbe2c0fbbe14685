import struct
import zlib

import numpy as np
import pytest

from hoap2_description.sensors import SensorFrame
from hw.exceptions import PacketError
from hw.protocol import (
    BRIDGE_COUNTERS,
    HEADER,
    MAX_DATAGRAM,
    Mode,
    PacketType,
    SequenceFilter,
    Status,
    command_payload,
    decode,
    encode,
    joint_count_payload,
    mode_payload,
    sensor_payload,
)


def sensors_datagram(n=25):
    frame = SensorFrame(1.5, np.arange(n) * 0.01, np.array([0.1, 0.2, 0.3]),
                        np.array([0, 0, 9.81]), np.arange(8.0), np.full(7, np.nan))
    counters = {name: i for i, name in enumerate(BRIDGE_COUNTERS)}
    payload = sensor_payload(7, 41, Status.ESTOP | Status.VELOCITY_CLAMPED, Mode.TRACK, frame,
                             counters)
    return encode(PacketType.SENSORS, 99, 3, 5_000, payload), frame, counters


def test_header_layout_is_as_documented():
    datagram = encode(PacketType.HEARTBEAT, 0xDEADBEEF, 7, 123456789, b"")
    assert HEADER.size == 24 and len(datagram) == 28
    assert datagram[:2] == b"H2" and datagram[2] == 1 and datagram[3] == 0x02
    assert struct.unpack_from("<IIQHH", datagram, 4) == (0xDEADBEEF, 7, 123456789, 0, 0)
    assert struct.unpack_from("<I", datagram, 24)[0] == zlib.crc32(datagram[:24])


def test_command_round_trip_is_exact():
    q = np.random.default_rng(1).normal(size=25)
    datagram = encode(PacketType.COMMAND, 5, 9, 10, command_payload(q))
    assert len(datagram) == 24 + 4 + 200 + 4
    packet = decode(datagram)
    assert (packet.type, packet.session, packet.seq, packet.stamp_ns) == (PacketType.COMMAND,
                                                                          5, 9, 10)
    np.testing.assert_array_equal(packet.body, q)


def test_sensor_round_trip():
    datagram, frame, counters = sensors_datagram()
    assert len(datagram) <= MAX_DATAGRAM
    report = decode(datagram).body
    assert (report.host_session, report.ack_seq, report.mode) == (7, 41, Mode.TRACK)
    assert report.status == Status.ESTOP | Status.VELOCITY_CLAMPED
    np.testing.assert_array_equal(report.frame.q, frame.q)
    np.testing.assert_array_equal(report.frame.foot_forces, frame.foot_forces)
    assert np.all(np.isnan(report.frame.base_pose)) and report.frame.time == 1.5
    assert report.counters == counters


def test_small_payloads_round_trip():
    assert decode(encode(PacketType.CONNECT, 1, 1, 1, joint_count_payload(25))).body == 25
    assert decode(encode(PacketType.SET_MODE, 1, 1, 1, mode_payload(Mode.HOLD))).body is Mode.HOLD


def reason(data):
    with pytest.raises(PacketError) as error:
        decode(data)
    return error.value.reason


def test_each_defect_has_its_reason():
    good = encode(PacketType.COMMAND, 1, 1, 1, command_payload(np.zeros(25)))
    assert reason(b"") == "malformed"
    assert reason(b"XX" + good[2:]) == "malformed"
    assert reason(good[:-1]) == "bad_checksum"
    assert reason(good[:10] + bytes([good[10] ^ 4]) + good[11:]) == "bad_checksum"
    assert reason(bytes(MAX_DATAGRAM + 1)) == "oversized"

    def resealed(body):
        return body + struct.pack("<I", zlib.crc32(body))

    assert reason(resealed(good[:2] + b"\x02" + good[3:-4])) == "bad_version"
    assert reason(resealed(good[:3] + b"\x7f" + good[4:-4])) == "unknown_type"
    assert reason(resealed(good[:-12])) == "bad_length"  # header length no longer matches
    short = encode(PacketType.COMMAND, 1, 1, 1, command_payload(np.zeros(25))[:-8])
    assert reason(short) == "bad_length"  # 25 joints announced, 24 sent
    assert reason(encode(PacketType.SET_MODE, 1, 1, 1, bytes([9, 0, 0, 0]))) == "malformed"
    assert reason(encode(PacketType.HEARTBEAT, 1, 1, 1, b"x")) == "bad_length"


def test_decode_raises_only_packet_errors_whatever_the_bytes():
    rng = np.random.default_rng(0)
    datagram, _, _ = sensors_datagram()
    command = encode(PacketType.COMMAND, 1, 1, 1, command_payload(np.zeros(25)))
    for _ in range(5000):
        choice = rng.integers(3)
        if choice == 0:
            data = rng.bytes(int(rng.integers(0, 1200)))
        else:
            base = bytearray(datagram if choice == 1 else command)
            for _ in range(int(rng.integers(1, 4))):
                base[int(rng.integers(len(base)))] = int(rng.integers(256))
            data = bytes(base[: int(rng.integers(1, len(base) + 1))])
        try:
            decode(data)
        except PacketError:
            pass


def packet(seq, stamp_ns):
    return decode(encode(PacketType.HEARTBEAT, 1, seq, stamp_ns))


def test_sequence_filter_refuses_duplicates_reordering_and_stale_packets():
    accepted = SequenceFilter(max_age=0.05)
    offset = 10**12  # the clocks disagree by 1000 s: only differences matter
    accepted.check(packet(1, 0), offset)
    accepted.check(packet(2, 10_000_000), offset + 10_000_000)
    for seq, stamp, receive, expected in [(2, 10_000_000, 11_000_000, "duplicate"),
                                          (1, 0, 12_000_000, "out_of_order"),
                                          (3, 20_000_000, 90_000_000, "stale")]:
        with pytest.raises(PacketError) as error:
            accepted.check(packet(seq, stamp), offset + receive)
        assert error.value.reason == expected
    accepted.check(packet(3, 95_000_000), offset + 96_000_000)  # a fresh 3 is fine after all


def test_slow_sender_clock_is_not_mistaken_for_staleness():
    accepted = SequenceFilter(max_age=0.01, drift=200e-6)
    for i in range(1, 2000):  # 100 ppm slow sender over 200 s: 20 ms of apparent delay
        receive = i * 100_000_000
        accepted.check(packet(i, int(receive * (1 - 100e-6))), receive)
