"""Learning on a robot behind a bridge (``hoap2-learn --robot bridge HOST:PORT``), against a
real ``hoap2-bridge --emulated`` subprocess on loopback: the operator's confirmations through
stdin, Ctrl-C as an emergency stop that reaches the bridge, a fall seen by the IMU stopping the
servos, and a job that resumes and completes."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from hoap2_description.exitcodes import ExitCode
from hoap2_description.joints import index_of
from hoap2_description.poses import home_pose
from hw.exceptions import EmergencyStopError
from planner.checkpoint import CheckpointStore
from planner.config import LearningConfig
from planner.runner import BridgeOptions, Runner, RunTargets, robot_factory_of

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
SHORT = ["--cycles", "2", "--episodes", "1", "--scales", "", "--start-scale", "1.0",
         "--no-plots", "--no-replay", "--quiet", "--cycle-generations", "10"]
"""A short job: what these tests need of its plans is that they exist, within the waits."""
LATCHED = re.compile(r"emergency stop latched at robot time ([0-9.]+) s")


class Process:
    """A subprocess whose stdout and stderr lines are collected as they come."""

    def __init__(self, argv: list[str], stdin: int | None = subprocess.DEVNULL) -> None:
        self.popen = subprocess.Popen(argv, cwd=ROOT, env=ENV, stdin=stdin, text=True,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.out: list[str] = []
        self.err: list[str] = []
        self._readers = [threading.Thread(target=self._collect, args=(stream, lines))
                         for stream, lines in ((self.popen.stdout, self.out),
                                               (self.popen.stderr, self.err))]
        for reader in self._readers:
            reader.start()

    @staticmethod
    def _collect(stream, lines: list[str]) -> None:
        for line in stream:
            lines.append(line.rstrip("\n"))

    def wait_for(self, pattern: str, lines: list[str], timeout: float = 60.0,
                 count: int = 1) -> re.Match:
        """The ``count``-th of ``lines`` (``out`` or ``err``) matching ``pattern``, as it comes;
        fails after ``timeout`` s, or once the process has ended and fewer did."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ended = not any(reader.is_alive() for reader in self._readers)
            found = [m for line in list(lines) if (m := re.search(pattern, line))]
            if len(found) >= count:
                return found[count - 1]
            if ended:
                break
            time.sleep(0.02)
        raise AssertionError(f"no {pattern!r} (exit {self.popen.poll()}):\n"
                             + "\n".join(self.out + self.err))

    def finish(self, timeout: float = 120.0) -> int:
        code = self.popen.wait(timeout)
        for reader in self._readers:
            reader.join()
        return code


@pytest.fixture
def emulated_bridge():
    """Start ``hoap2-bridge --emulated --reset-on-connect`` (robot given) on a free port; yields
    (process, port); stopped with SIGTERM afterwards."""
    started: list[Process] = []

    def start(robot: str = "sim") -> tuple[Process, int]:
        bridge = Process([sys.executable, "-m", "hw.bridge", "--emulated", "--port", "0",
                          "--reset-on-connect", "--robot", robot])
        started.append(bridge)
        port = int(bridge.wait_for(r"listening on 127\.0\.0\.1:(\d+)", bridge.out).group(1))
        return bridge, port

    yield start
    for bridge in started:
        if bridge.popen.poll() is None:
            bridge.popen.send_signal(signal.SIGTERM)
        bridge.finish()


def hoap2_learn(out: Path, robot: list[str], *flags: str,
                stdin: int | None = subprocess.PIPE) -> Process:
    return Process([sys.executable, "-m", "planner.cli", "--out", str(out), "--robot", *robot,
                    *SHORT, *flags], stdin=stdin)


def test_ctrl_c_stops_the_servos_on_the_bridge_and_the_job_resumes_to_its_report(
        emulated_bridge, tmp_path):
    """Run 0 in real time; the operator confirms run 1 and presses Ctrl-C during it: the
    e-stop reaches the bridge (its log; a new host finds it latched), exit 130 with one line,
    run 0 kept. Resumed (lockstep): the operator confirms run 1 and stops with q before run 2.
    Resumed again with confirmations fed through stdin: it completes and writes its report."""
    bridge, port = emulated_bridge("sim")
    out = tmp_path / "out"
    first = hoap2_learn(out, ["bridge", f"127.0.0.1:{port}"])  # two arguments
    first.wait_for(r"^next: run 1, final at scale 1\.00", first.err)
    first.popen.stdin.write("\n")
    first.popen.stdin.flush()
    bridge.wait_for(r"host session \w+ connected", bridge.out, count=2)  # run 1's
    time.sleep(1.0)  # into run 1: hold 0.5 s, blend 1 s, 2 cycles of 1.12 s, in real time
    first.popen.send_signal(signal.SIGINT)
    assert first.finish() == ExitCode.INTERRUPTED
    interrupted = [line for line in first.err if "interrupted" in line]
    assert len(interrupted) == 1 and first.err[-1] == interrupted[0], first.err
    assert re.match(r"hoap2-learn: interrupted: emergency stop at [0-9.]+ s of the run: the "
                    r"servos hold their pose; the same command resumes", interrupted[0])
    assert "Traceback" not in "\n".join(first.err)
    latched = bridge.wait_for(LATCHED.pattern, bridge.out, timeout=5)
    assert 0.0 < float(latched.group(1)) < 5.0  # during run 1 (the robot's clock restarts)
    from hw import Hoap2Robot

    with pytest.raises(EmergencyStopError, match="emergency stop is latched"):
        Hoap2Robot("127.0.0.1", port).connect()  # the bridge's own state: still latched
    assert [r["kind"] for r in CheckpointStore(out).runs()] == ["episode"]

    second = hoap2_learn(out, [f"bridge 127.0.0.1:{port}"], "--pacing", "lockstep")  # one
    second.popen.stdin.write("\nq\n")
    second.popen.stdin.flush()
    assert second.finish() == ExitCode.INTERRUPTED
    assert second.err[-1].startswith("hoap2-learn: stopped by the operator before run 2; "
                                     f"the checkpoint in {out} is kept"), second.err
    assert any("emergency stop released" in line for line in bridge.out)
    assert [r["kind"] for r in CheckpointStore(out).runs()] == ["episode", "final"]

    third = hoap2_learn(out, ["bridge", f"127.0.0.1:{port}"], "--pacing", "lockstep")
    third.popen.stdin.write("\n" * 20)
    third.popen.stdin.close()
    code = third.finish()
    report = json.loads((out / "report.json").read_text())
    assert code == ExitCode.SUCCESS, third.err
    prompts = [line for line in third.err if line.startswith("next: run ")]
    runs = report["runs"]
    assert len(prompts) == len(runs) - 2  # every run after the job's first, in this invocation
    assert report["config"]["robot"] == f"bridge 127.0.0.1:{port}"
    assert report["identity"]["robot"]["name"] == f"bridge 127.0.0.1:{port}"
    assert report["invocations"] == 3 and report["finished"]
    # the emulated nominal robot reports its trunk pose: the distance is what it reported
    assert all(r["distance"] is not None and r["distance"] > 0.05 for r in runs)
    assert "report" in "\n".join(third.out) and "Traceback" not in "\n".join(third.err)


def test_a_fall_seen_by_the_imu_stops_the_servos_on_the_bridge(emulated_bridge):
    """On a perturbed emulated robot (no trunk pose reported), a run that tips the robot over
    (both hips pitched 0.6 rad over 1.1 s) ends at the IMU's fall: the e-stop latches on
    the bridge within a few command periods of the fall time, the run is recorded as fallen
    with its distance unknown, and the next robot's e-stop is released only once confirmed."""
    bridge, port = emulated_bridge("sim-gap:2")
    config = LearningConfig(robot=f"bridge 127.0.0.1:{port}")
    factory = robot_factory_of(config, 0.01, BridgeOptions("lockstep", confirm=False))
    lean = home_pose() + np.clip(np.linspace(-0.5, 3, 400), 0, 1)[:, None] * 0.6 * np.isin(
        np.arange(25), index_of(["right_hip_pitch", "left_hip_pitch"]))[None]
    run = Runner(config, 0.01, factory).run(RunTargets(lean, cycle_start=50, cycle_length=100))
    summary = run.summary
    stop = summary["emergency_stop"]
    assert stop["reason"] == "fall" and stop["acknowledged"], stop
    assert summary["fell"] and summary["fell_detected"] and len(run.log) < len(lean)
    assert 0 <= stop["time"] - summary["fall_time_detected"] <= 0.05 + 1e-9
    assert summary["distance"] is None and summary["yaw_drift_deg"] is None  # unknown
    latched = float(bridge.wait_for(LATCHED.pattern, bridge.out, timeout=5).group(1))
    assert abs(latched - stop["time"]) <= 0.02  # the servos held within two periods of it
    # the next run's robot: released (unattended), tracking, standing again after the reset
    again = Runner(config, 0.01, factory).run(RunTargets(np.tile(home_pose(), (60, 1)), 10, 50))
    assert not again.summary["fell_detected"] and "emergency_stop" not in again.summary
    assert any("emergency stop released" in line for line in bridge.out)
