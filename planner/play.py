"""``hoap2-play``: play a learned plan on a robot through the learning's own runner, and report.

    hoap2-play learn-out/plan.npz                          # the nominal simulated HOAP-2
    hoap2-play learn-out/plan.npz --robot sim-gap:3 --out play-out --cycles 4
    hoap2-play learn-out/plan.npz --robot bridge 127.0.0.1:15000

PLAN is a ``plan.npz`` as ``hoap2-learn`` writes it, with the ``subspace.npz`` it was executed in
beside it. The run is the learning's (``planner.runner.Runner``): the home pose held, the blend
into the cycle, the cycle repeated, through the balance filter, with the settings of the
``report.json`` beside the plan (the defaults if there is none). ``--robot`` and ``--cycles``
replace that report's robot and cycles per episode. With ``--out`` the log (``log.npz``), the
run's summary (``play.json``) and, on a ``sim-gap`` robot, its perturbations (``robot_gap.json``,
for evaluation) are written there, each atomically.

A simulated robot's figures are its ground truth's (``run_summary``); ``fell_detected`` is what
the robot itself reported (the IMU's rule where it reports no trunk pose). ``bridge HOST:PORT``
is the physical HOAP-2, or the emulated one behind ``hoap2-bridge --emulated``, through
``planner.runner.BridgeRobots`` (``hw.SafeRobot(hw.Hoap2Robot(HOST, PORT))``, ``--pacing``
realtime or, against an emulated bridge only, lockstep): its figures are what it reports (with
no trunk pose, distance, drift and yaw are unknown); Ctrl-C and a fall are emergency stops.

Exit status (``hoap2_description.exitcodes.ExitCode``): 0 when the robot did not fall, 4 when it
fell, 1 on bad input or an error, 2 on a usage error, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from eigenpose.subspace import ActionSubspace
from hoap2_description.exceptions import Hoap2Error
from hoap2_description.exitcodes import ExitCode
from hoap2_description.fileio import atomic_write_bytes, software_versions, software_versions_line
from planner.checkpoint import check_output_directory
from planner.config import LearningConfig
from planner.exceptions import InvalidPlanError
from planner.plan import Plan
from planner.report import UNKNOWN
from planner.runner import (
    PACINGS,
    ROBOT_SPECS,
    BridgeOptions,
    ExecutedRun,
    Runner,
    bridge_spec_as_one,
    robot_factory_of,
)


@dataclass(frozen=True)
class PlayResult:
    """run: the ``ExecutedRun`` (its ``summary``: ``run_summary``).  robot: the spec played on.
    files: what was written into ``--out``, by name."""

    run: ExecutedRun
    robot: str
    files: dict[str, Path] = field(default_factory=dict)


def learning_settings(plan_path: Path) -> LearningConfig:
    """The settings of the learning run that wrote ``plan_path``: its ``report.json``'s
    ``config`` if there is one beside it (``LearningConfig.completed``: an older report's
    plan plays as it ran), else the defaults."""
    report = plan_path.with_name("report.json")
    if not report.exists():
        return LearningConfig()
    try:
        return LearningConfig.from_dict(
            LearningConfig.completed(json.loads(report.read_text())["config"]))
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise InvalidPlanError(f"{report}: expected hoap2-learn's report.json with its "
                               f"'config' ({exc!r})") from None


def play(plan_path: str | os.PathLike, robot: str = "sim", out: str | os.PathLike | None = None,
         cycles: int | None = None, pacing: str = "realtime") -> PlayResult:
    """Play the plan at ``plan_path`` (its ``subspace.npz`` beside it) on ``robot`` (one of
    ``planner.runner.ROBOT_SPECS``), ``cycles`` times (default: the learning's cycles per
    episode), writing into ``out`` if given; ``pacing``: a bridge robot's
    (``planner.runner.PACINGS``). See the module's documentation."""
    plan_path = Path(plan_path)
    plan = Plan.load(plan_path)
    subspace_path = plan_path.with_name("subspace.npz")
    if not subspace_path.exists():
        raise InvalidPlanError(f"{subspace_path}: not found; hoap2-play needs the subspace the "
                               f"plan was executed in beside {plan_path.name}, as hoap2-learn "
                               "writes it")
    subspace = ActionSubspace.load(subspace_path)
    if plan.coords.shape[1] != subspace.dim:
        raise InvalidPlanError(f"{plan_path}: coords have {plan.coords.shape[1]} columns, "
                               f"{subspace_path} is {subspace.dim}-D")
    settings = learning_settings(plan_path)
    changes: dict[str, Any] = {"robot": robot}
    if cycles is not None:
        changes["cycles_per_episode"] = cycles
    config = dataclasses.replace(settings, **changes)
    # one run, started by the operator: nothing to confirm
    factory = robot_factory_of(config, plan.command_period, BridgeOptions(pacing, confirm=False))
    out_dir = None if out is None else check_output_directory(out)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    runner = Runner(config, plan.command_period, factory)
    run = runner.run(runner.coords_targets(subspace, plan.coords),
                     {"source": "planner.play", "plan": str(plan_path), "robot": robot})
    files: dict[str, Path] = {}
    if out_dir is not None:
        gap = getattr(factory, "gap", None)
        if gap is not None:
            files["robot_gap"] = gap.save(out_dir / "robot_gap.json")
        files["log"] = run.log.save(out_dir / "log.npz")
        summary = {"plan": str(plan_path), "robot": robot,
                   "cycles": config.cycles_per_episode, **run.summary,
                   "software_versions": software_versions()}
        files["summary"] = atomic_write_bytes(out_dir / "play.json", json.dumps(
            summary, indent=1).encode())
    return PlayResult(run, robot, files)


def format_summary(result: PlayResult) -> str:
    """The run's figures, one per line."""
    s = result.run.summary
    fell = f"yes, at {s['fall_time']:.2f} s" if s["fell"] else "no"
    lines = [f"robot             {result.robot}",
             f"fell              {fell}"]
    if s["fell_detected"] != s["fell"]:
        lines.append("fell (reported)   " + (f"yes, at {s['fall_time_detected']:.2f} s"
                                             if s["fell_detected"] else "no"))
    if s.get("emergency_stop"):
        lines.append(f"emergency stop    {s['emergency_stop']['reason']}, at "
                     f"{s['emergency_stop']['time']:.2f} s")
    if s["distance"] is None:
        lines.append(f"distance, drift, yaw  {UNKNOWN} (the robot reports no trunk pose)")
    else:
        lines += [f"distance          {s['distance']:.3f} m",
                  f"lateral drift     {s['lateral_drift']:+.3f} m",
                  f"yaw drift         {s['yaw_drift_deg']:+.1f}° (max {s['max_yaw_deg']:.1f}°)"]
    lines += [
              f"steps             {s['steps']} ({'stepping' if s['stepping'] else 'not stepping'})",
              "gyro RMS x/y/z    " + " / ".join(f"{v:.3f}" for v in s["gyro_rms"]) + " rad/s",
              f"duration          {s['duration']:.2f} s",
              software_versions_line()]
    lines += [f"{name:<18}{path}" for name, path in result.files.items()]
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hoap2-play", description=__doc__.split("\n")[0])
    parser.add_argument("plan", metavar="PLAN", help="a plan.npz written by hoap2-learn")
    parser.add_argument("--robot", default="sim", metavar="SPEC",
                        help="the robot: " + " | ".join(ROBOT_SPECS) + " (default sim; "
                             "'bridge HOST:PORT' as one argument or two)")
    parser.add_argument("--pacing", choices=PACINGS, default="realtime",
                        help="a bridge robot's: realtime (default, the physical robot) or "
                             "lockstep (only hoap2-bridge --emulated)")
    parser.add_argument("--out", metavar="DIR", help="write log.npz, play.json (and, on a "
                        "sim-gap robot, robot_gap.json) here")
    parser.add_argument("--cycles", type=int, metavar="N",
                        help="cycles to play (default: the learning's cycles per episode)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(bridge_spec_as_one(sys.argv[1:] if argv is None else argv))
    robot = args.robot
    if args.cycles is not None and args.cycles < 1:
        parser.error(f"--cycles {args.cycles}: expected an integer >= 1")
    try:
        result = play(args.plan, robot, args.out, args.cycles, args.pacing)
    except (Hoap2Error, ValueError, OSError) as exc:
        print(f"hoap2-play: error: {exc}", file=sys.stderr)
        return ExitCode.ERROR
    except KeyboardInterrupt as interrupt:  # its text: the emergency stop of a bridge robot
        print(f"hoap2-play: interrupted{': ' if interrupt.args else ''}{interrupt}",
              file=sys.stderr)
        return ExitCode.INTERRUPTED
    if args.json:
        print(json.dumps({"robot": robot, **result.run.summary}, indent=1))
    else:
        print(format_summary(result))
    return ExitCode.FELL if result.run.summary["fell"] else ExitCode.SUCCESS


if __name__ == "__main__":
    sys.exit(main())
