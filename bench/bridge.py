"""Bridge benchmark: sustained command rate and round-trip latency on loopback.

Runs ``python -m hw.bridge --emulated --period 0.001`` (the MuJoCo emulation stepped at the
HOAP-2's 1 kHz servo rate) in its own process and drives it with ``Hoap2Robot`` at ``--rate``
commands per second (real-time pacing). Round trip: from sending a COMMAND to receiving the first
SENSORS frame that acknowledges it, which in lockstep includes one 1 ms physics step. The peer in
the same run is a bare UDP echo process, driven the same way with datagrams of the same size:
the floor the link itself costs on this machine.

    python bench/bridge.py [--duration 5] [--rate 1000] [--priority N]

``--priority N`` runs every process of the measurement (echo, bridge, this host) under SCHED_FIFO
priority N, as on the robot's RT-Linux control PC; without it they share the CPU like any job.

Targets: 1 kHz sustained, p99 round trip < 2 ms.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import socket
import subprocess
import sys
import threading
import time

import numpy as np

from hoap2_description.fileio import software_versions_line
from hw.bridge import set_realtime_priority
from hw.hoap2 import Hoap2Robot
from hw.protocol import BRIDGE_REJECTIONS, PacketType, command_payload, encode

ECHO = """
import os, socket, sys
if int(sys.argv[2]):
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(sys.argv[2])))
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
s.settimeout(float(sys.argv[1]))
print(s.getsockname()[1], flush=True)
try:
    while True:
        data, address = s.recvfrom(2048)
        s.sendto(data, address)
except TimeoutError:
    pass
"""
PERCENTILES = (50, 90, 99, 99.9)


def paced(rate: float, duration: float):
    """Yield 1, 2, ... once per 1/rate s for ``duration`` s (deadline pacing, no drift)."""
    period = 1.0 / rate
    deadline = time.monotonic()
    end = deadline + duration
    count = 0
    while deadline < end:
        count += 1
        yield count
        deadline += period
        remaining = deadline - time.monotonic()
        if remaining > 0:
            time.sleep(remaining)


def run_echo(rate: float, duration: float, size: int, priority: int) -> tuple[np.ndarray, float]:
    """Round trips (s) of ``size``-byte datagrams to a UDP echo process, and the rate achieved."""
    echo = subprocess.Popen([sys.executable, "-c", ECHO, str(duration + 5), str(priority)],
                            stdout=subprocess.PIPE, text=True)
    port = int(echo.stdout.readline())
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect(("127.0.0.1", port))
    sock.settimeout(0.5)
    sent: dict[int, float] = {}
    trips: list[float] = []
    done = threading.Event()

    def receive():
        while not done.is_set():
            try:
                data = sock.recv(2048)
            except TimeoutError:
                continue
            start = sent.pop(int.from_bytes(data[:8], "little"), None)
            if start is not None:
                trips.append(time.monotonic() - start)

    receiver = threading.Thread(target=receive, daemon=True)
    receiver.start()
    start = time.monotonic()
    count = 0
    for count in paced(rate, duration):
        sent[count] = time.monotonic()
        sock.send(count.to_bytes(8, "little") + bytes(size - 8))
    elapsed = time.monotonic() - start
    time.sleep(0.1)
    done.set()
    receiver.join()
    sock.close()
    echo.terminate()
    echo.wait()
    return np.array(trips), count / elapsed


def run_bridge(rate: float, duration: float, priority: int
               ) -> tuple[np.ndarray, float, dict, dict]:
    priority_option = ["--realtime-priority", str(priority)] if priority else []
    bridge = subprocess.Popen(
        [sys.executable, "-m", "hw.bridge", "--emulated", "--period", str(1.0 / rate),
         "--port", "0", "--duration", str(duration + 30), *priority_option],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = bridge.stdout.readline()
        if "listening on" not in line:
            raise SystemExit(f"bridge did not start: {line}{bridge.stderr.read()}")
        port = int(line.split("127.0.0.1:")[1].split(",")[0])
        with Hoap2Robot("127.0.0.1", port, command_period=1.0 / rate) as robot:
            q = robot.read().q
            start = time.monotonic()
            count = 0
            for _ in paced(rate, duration):
                robot.command(q)
                count += 1
            elapsed = time.monotonic() - start
            time.sleep(0.1)
            trips = robot.round_trips()
            bridge_counters = robot.report.counters
            host_counters = dict(robot.counters)
    finally:
        bridge.terminate()
        bridge.communicate(timeout=10)
    return trips, count / elapsed, bridge_counters, host_counters


def describe(name: str, trips: np.ndarray, rate: float, sent: int) -> str:
    ms = np.percentile(trips, PERCENTILES) * 1e3 if len(trips) else [np.nan] * len(PERCENTILES)
    figures = "  ".join(f"p{p:g} {v:.3f}" for p, v in zip(PERCENTILES, ms, strict=True))
    worst = trips.max() * 1e3 if len(trips) else np.nan
    return (f"{name:<28} {rate:8.1f} /s  answered {len(trips)}/{sent}   round trip ms: "
            f"{figures}  max {worst:.3f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=5.0, help="s per measurement")
    parser.add_argument("--rate", type=float, default=1000.0, help="commands per second")
    parser.add_argument("--priority", type=int, default=0,
                        help="SCHED_FIFO priority for every process (0: normal scheduling)")
    args = parser.parse_args(argv)
    print(software_versions_line(), flush=True)
    if args.priority:
        set_realtime_priority(args.priority)
    gc.freeze()  # as the bridge does: no full garbage-collector pass over the setup's objects
    size = len(encode(PacketType.COMMAND, 0, 0, 0, command_payload(np.zeros(25))))
    scheduling = f"SCHED_FIFO {args.priority}" if args.priority else "normal scheduling"
    print(f"loopback, {platform.python_implementation()} {platform.python_version()}, "
          f"{args.duration:g} s at {args.rate:g}/s, COMMAND datagrams of {size} bytes, "
          f"{scheduling}, "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    echo_trips, echo_rate = run_echo(args.rate, args.duration, size, args.priority)
    print(describe("peer: bare UDP echo", echo_trips, echo_rate, round(echo_rate * args.duration)))
    trips, rate, bridge_counters, host_counters = run_bridge(args.rate, args.duration,
                                                             args.priority)
    print(describe("Hoap2Robot -> hw.bridge (sim)", trips, rate, round(rate * args.duration)))
    rejected = {r: bridge_counters[r] for r in BRIDGE_REJECTIONS if bridge_counters[r]}
    print(f"bridge: received {bridge_counters['received']}, accepted "
          f"{bridge_counters['accepted']}, rejected {rejected or 'none'}, frames sent "
          f"{bridge_counters['frames_sent']}; host: accepted {host_counters['accepted']} frames, "
          f"overruns {host_counters['overruns']}")
    p99 = np.percentile(trips, 99) * 1e3 if len(trips) else np.inf
    sustained = rate >= 0.99 * args.rate and len(trips) >= 0.99 * rate * args.duration
    print(f"target 1 kHz sustained: {'met' if sustained else 'NOT met'} "
          f"({rate:.1f}/s, {len(trips)} acknowledged); p99 < 2 ms: "
          f"{'met' if p99 < 2 else 'NOT met'} ({p99:.3f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
