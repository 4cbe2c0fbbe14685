"""The robot-side end of the UDP link: takes commands, applies its own safety, drives an adapter.

Run it on the robot's control PC (``python -m hw.bridge --vendor mypkg.hoap2:Driver``) or in
front of the MuJoCo emulation (``python -m hw.bridge --emulated``). Its rules hold whatever the
host does (``hw/README.md`` lists them with their parameters):

- only packets that decode, belong to the bound host session and are newer than the last one
  and not stale are acted on; every datagram is counted as accepted or under one rejection reason;
- joint targets are followed only in TRACK mode, never while the emergency stop is latched,
  and only through the position and speed limits (per servo tick);
- no valid command for ``watchdog_timeout`` while tracking: hold; for ``ramp_after``: ramp to
  the adapter's safe pose at ``ramp_velocity``; the next valid command resumes tracking from
  wherever the hold or the ramp left the joints, under the speed limits;
- ESTOP latches until CLEAR_ESTOP: the servos hold the pose measured when it arrived.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import json
import logging
import os
import secrets
import select
import signal
import socket
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from hoap2_description.exitcodes import ExitCode
from hw.adapter import RobotAdapter
from hw.background import BackgroundLoop
from hw.exceptions import AdapterError, PacketError
from hw.protocol import (
    BRIDGE_COUNTERS,
    SOCKET_BUFFER,
    Mode,
    Packet,
    PacketType,
    SequenceFilter,
    Status,
    decode,
    encode,
    sensor_payload,
)

log = logging.getLogger(__name__)

RECEIVE_BUFFER = 65536  # bytes: read whole datagrams, however long, to refuse them as oversized


@dataclass(frozen=True)
class BridgeConfig:
    """The bridge's safety parameters.

    watchdog_timeout: s without a valid command, while tracking, before holding.
    ramp_after: s without a valid command before ramping to the safe pose.
    ramp_velocity: rad/s, speed cap of that ramp (the joints' own limits apply too).
    max_age: s; commands older than this (see ``SequenceFilter``) are stale.
    report_every: real-time adapters: send a SENSORS frame every this many servo ticks.
    """

    watchdog_timeout: float = 0.05
    ramp_after: float = 0.5
    ramp_velocity: float = 0.5
    max_age: float = 0.05
    report_every: int = 1

    def __post_init__(self):
        if not 0 < self.watchdog_timeout < self.ramp_after:
            raise ValueError("BridgeConfig: need 0 < watchdog_timeout < ramp_after")
        if self.ramp_velocity <= 0 or self.max_age <= 0 or self.report_every < 1:
            raise ValueError("BridgeConfig: ramp_velocity, max_age > 0 and report_every >= 1")


class BridgeServer(BackgroundLoop):
    """Serves one host at a time on a UDP port, driving ``adapter`` (opened by the caller).

    host, port: address to bind (port 0: any free port; see ``address``).
    The caller opens and closes the adapter, so that a bridge can be restarted in front of a
    robot that keeps running.
    """

    def __init__(self, adapter: RobotAdapter, host: str = "127.0.0.1", port: int = 0,
                 config: BridgeConfig = BridgeConfig()):
        super().__init__()
        self.adapter = adapter
        self.config = config
        self.limits = adapter.limits
        self._ramp_limits = replace(self.limits, velocity=np.minimum(self.limits.velocity,
                                                                     config.ramp_velocity))
        self.session = secrets.randbits(32) or 1
        self.counters = dict.fromkeys(BRIDGE_COUNTERS, 0)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, SOCKET_BUFFER)
        self._socket.bind((host, port))
        self._socket.setblocking(False)
        self._seq = 0
        self._host_session = 0
        self._host_address = None
        self._filter: SequenceFilter | None = None
        self._ack_seq = 0
        self._mode = Mode.HOLD
        self._estopped = False
        self._holding = False
        self._ramping = False
        self._clamped = 0
        self._frame = adapter.read()
        held = adapter.servo_targets()
        self._target = self._measured_pose() if held is None else self.limits.clip(held)
        self._desired = self._target
        self._estop_pose = self._target
        now = time.monotonic_ns()
        self._last_command_ns = now
        self._last_packet_ns = now
        self._last_tick_ns = now
        self._ticks = 0
        self._fresh_command = False

    @property
    def address(self) -> tuple[str, int]:
        return self._socket.getsockname()

    @property
    def status(self) -> Status:
        return Status(self._status_bits())

    def _status_bits(self) -> int:
        return (self._clamped | (Status.ESTOP.value if self._estopped else 0)
                | (Status.WATCHDOG_HOLD.value if self._holding else 0)
                | (Status.WATCHDOG_RAMP.value if self._ramping else 0))

    @property
    def mode(self) -> Mode:
        return self._mode

    def serve(self, duration: float | None = None) -> None:
        """Run until ``stop()`` (or for ``duration`` s)."""
        end = None if duration is None else time.monotonic() + duration
        while not self._stop.is_set() and (end is None or time.monotonic() < end):
            if self.adapter.lockstep:
                self._serve_lockstep_once()
            else:
                self._drain()
                self._tick()
                if self._ticks % self.config.report_every == 0:
                    self._report()

    thread_name = "hw-bridge"

    def _loop(self) -> None:
        self.serve()

    def _release(self) -> None:
        """Release the port (the adapter stays open)."""
        self._socket.close()

    def handle(self, data: bytes, address, receive_ns: int) -> None:
        """Act on one datagram, or file it under one rejection reason. Never raises on bad bytes."""
        self.counters["received"] += 1
        try:
            packet = decode(data)
            if packet.type is PacketType.SENSORS:
                raise PacketError("unknown_type", "SENSORS frames go from the bridge to a host")
            self._check_session(packet, receive_ns)
            self._filter.check(packet, receive_ns)
        except PacketError as error:
            self.counters[error.reason] += 1
            return
        self._ack_seq = packet.seq
        self._last_packet_ns = receive_ns
        self._host_address = address
        try:
            self._apply(packet, receive_ns)
        except PacketError as error:
            self.counters[error.reason] += 1
        else:
            self.counters["accepted"] += 1
        if packet.type is PacketType.COMMAND and self.adapter.lockstep and self._fresh_command:
            self._fresh_command = False
            self._tick()
        self._report()

    # -- packets ---------------------------------------------------------------------------

    def _check_session(self, packet: Packet, receive_ns: int) -> None:
        if packet.session == self._host_session and self._host_session:
            return
        if packet.type is not PacketType.CONNECT:
            raise PacketError("wrong_session", f"session {packet.session:08x} is not bound")
        if packet.body != len(self.adapter.joint_names):
            raise PacketError("bad_length", f"CONNECT for {packet.body} joints, the robot has "
                                            f"{len(self.adapter.joint_names)}")
        # A second host may take over only once the bound one has gone quiet.
        quiet = receive_ns - self._last_packet_ns > self.config.watchdog_timeout * 1e9
        if self._host_session and not quiet:
            raise PacketError("wrong_session", f"host session {self._host_session:08x} is active")
        self._host_session = packet.session
        log.info("host session %08x connected", packet.session)
        self._filter = SequenceFilter(self.config.max_age)
        self._mode = Mode.HOLD
        if self.adapter.host_connected():  # the emulated robot was reset: start from its pose
            self._frame = self.adapter.read()
            self._target = self._estop_pose = self._measured_pose()
        self._desired = self._target

    def _apply(self, packet: Packet, receive_ns: int) -> None:
        kind = packet.type
        if kind is PacketType.COMMAND:
            if self._estopped:
                raise PacketError("refused_estop", "emergency stop latched")
            if self._mode is not Mode.TRACK:
                raise PacketError("refused_mode", "joint targets need TRACK mode")
            q = packet.body
            if q.shape != self._target.shape or not np.isfinite(q).all():
                raise PacketError("unsafe_command", "wrong joint count, NaN or inf")
            self._desired = q
            self._last_command_ns = receive_ns
            self._holding = self._ramping = False
            self._fresh_command = True
        elif kind is PacketType.ESTOP:
            if not self._estopped:
                self._estop_pose = self._measured_pose()
                log.warning("emergency stop latched at robot time %.3f s: holding the "
                            "measured pose", self._frame.time)
            self._estopped = True
            self._enter_hold()
        elif kind is PacketType.CLEAR_ESTOP:
            if self._estopped:
                log.warning("emergency stop released at robot time %.3f s", self._frame.time)
            self._estopped = False
            self._enter_hold()
        elif kind is PacketType.SET_MODE:
            if self._estopped and packet.body is Mode.TRACK:
                raise PacketError("refused_estop", "clear the emergency stop before tracking")
            if packet.body is Mode.TRACK and self._mode is not Mode.TRACK:
                self._desired = self._target
                self._last_command_ns = receive_ns
                self._ramping = False
            self._mode = packet.body
            if self._mode is Mode.HOLD:
                self._enter_hold()

    def _enter_hold(self) -> None:
        self._mode = Mode.HOLD
        self._holding = self._ramping = False
        self._desired = self._target

    # -- servo ticks -----------------------------------------------------------------------

    def _tick(self) -> None:
        now = time.monotonic_ns()
        limits = self.limits
        silent = (now - self._last_command_ns) / 1e9
        if self._estopped:
            desired = self._estop_pose
        elif self._mode is Mode.TRACK and silent > self.config.ramp_after:
            if not self._ramping:
                self._ramping, self._holding = True, False
                self.counters["watchdog_ramps"] += 1
            desired, limits = self.adapter.safe_pose, self._ramp_limits
        elif self._mode is Mode.TRACK:
            if silent > self.config.watchdog_timeout and not self._holding:
                self._holding = True
                self.counters["watchdog_holds"] += 1
                self._desired = self._target
            desired = self._desired
        else:
            desired = self._target
        result = limits.limit(desired, self._target, self.adapter.servo_period)
        self.counters["position_clamps"] += result.position_clamped
        self.counters["velocity_clamps"] += result.velocity_clamped and not self._ramping
        # plain ints: IntFlag arithmetic costs microseconds, and this runs every servo tick
        self._clamped = ((Status.POSITION_CLAMPED.value if result.position_clamped else 0)
                         | (Status.VELOCITY_CLAMPED.value if result.velocity_clamped else 0))
        self._target = result.q
        self.adapter.write(self._target)
        self.adapter.step()
        self._frame = self.adapter.read()
        self._ticks += 1
        self._last_tick_ns = now

    def _acting_alone(self, now: int) -> bool:
        """Lockstep: True when the bridge, not the host, drives the robot (it ticks by itself)."""
        silent = now - self._last_command_ns > self.config.watchdog_timeout * 1e9
        return self._estopped or (self._mode is Mode.TRACK and silent)

    def _serve_lockstep_once(self) -> None:
        period_ns = int(self.adapter.servo_period * 1e9)
        now = time.monotonic_ns()
        if self._acting_alone(now):
            timeout = max(0.0, (self._last_tick_ns + period_ns - now) / 1e9)
        elif self._mode is Mode.TRACK:
            timeout = max(0.0, (self._last_command_ns - now) / 1e9 + self.config.watchdog_timeout)
        else:
            timeout = 0.05  # only to notice stop()
        readable, _, _ = select.select([self._socket], [], [], timeout)
        if readable:
            self._drain()
        now = time.monotonic_ns()
        if self._acting_alone(now) and now >= self._last_tick_ns + period_ns:
            self._tick()
            self._report()

    def _drain(self) -> None:
        while True:
            try:
                data, address = self._socket.recvfrom(RECEIVE_BUFFER)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. an ICMP error queued on the socket: not a datagram
                continue
            self.handle(data, address, time.monotonic_ns())

    def _report(self) -> None:
        if self._host_address is None:
            return
        self._seq += 1
        self.counters["frames_sent"] += 1
        payload = sensor_payload(self._host_session, self._ack_seq, self._status_bits(),
                                 self._mode, self._frame, self.counters)
        try:
            self._socket.sendto(encode(PacketType.SENSORS, self.session, self._seq,
                                       time.monotonic_ns(), payload), self._host_address)
        except OSError:
            pass  # the host is unreachable for now; the next frame will try again

    def _measured_pose(self) -> np.ndarray:
        """The measured pose clamped into range; an unreadable joint keeps its last target."""
        q = np.asarray(self._frame.q, dtype=float)
        previous = getattr(self, "_target", None)
        fallback = previous if previous is not None else self.adapter.safe_pose
        return self.limits.clip(np.where(np.isfinite(q), q, fallback))


# -- command line -------------------------------------------------------------------------

EMULATED_ADAPTER = "sim.bridge_adapter:SimulationAdapter"
"""The adapter ``--emulated`` drives: the MuJoCo simulation, loaded by name like a vendor class
because ``sim`` sits above ``hw`` and is never imported by it."""


def load_class(spec: str, base: type, option: str) -> type:
    """``package.module:ClassName`` → that class, which must subclass ``base``; ``option`` (the
    command-line flag) names the source in the ``AdapterError`` raised otherwise."""
    module_name, _, class_name = spec.partition(":")
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError, ValueError) as error:
        raise AdapterError(f"{option} {spec}: cannot load it ({error})") from error
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise AdapterError(f"{option} {spec}: not a {base.__module__}.{base.__qualname__} "
                           "subclass")
    return cls


def load_vendor(spec: str):
    """``package.module:ClassName`` → an instance of that ``VendorInterface`` subclass."""
    from hw.vendor import VendorInterface

    return load_class(spec, VendorInterface, "--vendor")()


def set_realtime_priority(priority: int) -> None:
    """Run this process under SCHED_FIFO: on a busy PC, a datagram then waits microseconds,
    not a scheduler time slice, for the bridge to wake."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, ValueError) as error:
        raise PermissionError(f"--realtime-priority {priority}: {error}") from error


def make_adapter(args) -> RobotAdapter:
    if args.emulated:
        emulation = load_class(EMULATED_ADAPTER, RobotAdapter, "--emulated")
        return emulation(servo_period=args.period, physics_dt=args.physics_dt, seed=args.seed,
                         robot=args.robot,
                         reset_settle=args.settle if args.reset_on_connect else None)
    from hw.vendor import EncoderScale, VendorAdapter

    offsets = None
    if args.encoder_offsets:
        path = Path(args.encoder_offsets)
        try:
            offsets = json.loads(path.read_text())["offsets"]
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise AdapterError(f"{path}: expected JSON {{\"offsets\": [25 tick counts]}} "
                               f"({error})") from error
    return VendorAdapter(load_vendor(args.vendor), EncoderScale.hoap2(offsets))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hoap2-bridge", description=__doc__.split("\n")[0])
    robot = parser.add_mutually_exclusive_group(required=True)
    robot.add_argument("--emulated", action="store_true", help="drive the MuJoCo emulation")
    robot.add_argument("--vendor", metavar="MODULE:CLASS",
                       help="drive the HOAP-2 through this hw.vendor.VendorInterface subclass")
    parser.add_argument("--encoder-offsets", metavar="JSON",
                        help='vendor: file {"offsets": [25 ticks at q = 0]} (default all 0)')
    parser.add_argument("--bind", default="127.0.0.1", help="address to listen on")
    parser.add_argument("--port", type=int, default=15000)
    parser.add_argument("--period", type=float, default=0.01,
                        help="emulated: s simulated per command (default 0.01)")
    parser.add_argument("--physics-dt", type=float, default=0.001)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--robot", default="sim", metavar="SPEC",
                        help="emulated: the robot simulated, 'sim' (the model itself, default) "
                             "or 'sim-gap:SEED' (a perturbed HOAP-2 drawn from SEED)")
    parser.add_argument("--reset-on-connect", action="store_true",
                        help="emulated: each new host session finds the robot reset at the "
                             "home pose, as an operator resets the physical one between runs")
    parser.add_argument("--settle", type=float, default=0.5,
                        help="emulated, with --reset-on-connect: s the reset robot settles "
                             "before its clock starts (default 0.5)")
    defaults = BridgeConfig()
    parser.add_argument("--watchdog-ms", type=float, default=defaults.watchdog_timeout * 1e3)
    parser.add_argument("--ramp-after-ms", type=float, default=defaults.ramp_after * 1e3)
    parser.add_argument("--ramp-velocity", type=float, default=defaults.ramp_velocity,
                        help="rad/s")
    parser.add_argument("--max-age-ms", type=float, default=defaults.max_age * 1e3)
    parser.add_argument("--report-every", type=int, default=defaults.report_every)
    parser.add_argument("--duration", type=float, help="stop after this many seconds")
    parser.add_argument("--realtime-priority", type=int, metavar="N",
                        help="run under SCHED_FIFO priority N (1-99; needs the right to)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="hw.bridge: %(message)s",
                        stream=sys.stdout)
    if args.vendor and (args.robot != "sim" or args.reset_on_connect):
        parser.error("--robot and --reset-on-connect are the emulated robot's: they need "
                     "--emulated")
    try:
        return _serve(args)
    except KeyboardInterrupt:  # before the server runs (e.g. while the model loads)
        print("hw.bridge: interrupted", file=sys.stderr)
        return ExitCode.INTERRUPTED


def _serve(args: argparse.Namespace) -> int:
    """Open the adapter, serve until ``--duration``, SIGTERM (exit 0) or Ctrl-C (exit 130)."""
    try:
        if args.realtime_priority:
            set_realtime_priority(args.realtime_priority)
        config = BridgeConfig(args.watchdog_ms / 1e3, args.ramp_after_ms / 1e3,
                              args.ramp_velocity, args.max_age_ms / 1e3, args.report_every)
        adapter = make_adapter(args)
        adapter.open()
    except (ValueError, AdapterError, PermissionError) as error:
        print(f"hw.bridge: {error}", file=sys.stderr)
        return ExitCode.ERROR
    try:
        server = BridgeServer(adapter, args.bind, args.port, config)
    except OSError as error:
        adapter.close()
        print(f"hw.bridge: cannot listen on {args.bind}:{args.port}: {error}", file=sys.stderr)
        return ExitCode.ERROR
    status = ExitCode.SUCCESS
    try:  # from here on, whatever stops the bridge (Ctrl-C included) stops the servos cleanly
        # Everything allocated so far (the model, numpy, mujoco) lives as long as the bridge:
        # take it out of the garbage collector's sweeps, whose full passes would otherwise
        # stall the servo loop for ~20 ms.
        gc.freeze()
        signal.signal(signal.SIGTERM, lambda *_: server._stop.set())
        host, port = server.address
        print(f"hw.bridge: listening on {host}:{port}, session {server.session:08x}", flush=True)
        server.serve(args.duration)
    except KeyboardInterrupt:
        status = ExitCode.INTERRUPTED
    finally:
        server.stop()
        adapter.close()
        print(f"hw.bridge: stopped; counters {json.dumps(server.counters)}", flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
