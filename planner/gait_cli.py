"""``hoap2-gait``: generate the reference walk, replay it open-loop in the simulation, report.

    hoap2-gait                                   # default gait (20 steps), kp 300 / kv 3
    hoap2-gait --steps 4 --json                  # a short walk, figures as JSON
    hoap2-gait --save-trajectory walk.npz --save-log walk-log.npz

Exit status (``hoap2_description.exitcodes.ExitCode``): 0 when the robot walked without
falling, 4 when it fell, 1 on bad input or an error (nothing is saved then), 2 on a usage
error, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import fields

from hoap2_description.exceptions import Hoap2Error
from hoap2_description.exitcodes import ExitCode
from hoap2_description.fileio import software_versions_line
from hoap2_description.sensors import SensorLog
from hoap2_description.trajectory import JointTrajectory
from planner.reference_gait import GaitParameters, generate_reference_gait
from planner.walk_report import WalkReport, reference_walk_report
from sim.cli import command_targets
from sim.model import DEFAULT_GAINS, FRICTION, ServoGains
from sim.simulation import Simulation

SETTLE_TIME = 0.5
"""s the simulated robot settles in the first pose before the clock starts."""


def replay(trajectory: JointTrajectory, simulation: Simulation,
           settle: float = SETTLE_TIME) -> SensorLog:
    """Play ``trajectory`` open-loop as joint targets from its first frame and trunk pose."""
    targets = command_targets(trajectory, simulation.command_period)
    base = None if trajectory.base_pose is None else trajectory.base_pose[0]
    simulation.reset(targets[0], base=base, settle=settle)
    return simulation.run(targets, {"source": "planner.reference_gait",
                                    "gait": trajectory.metadata.get("parameters", {})})


def walk(parameters: GaitParameters | None = None, gains: ServoGains = DEFAULT_GAINS,
         friction: float = FRICTION, seed: int = 0
         ) -> tuple[JointTrajectory, SensorLog, WalkReport]:
    """Generate the gait, replay it in a fresh simulation and measure the walk."""
    trajectory = generate_reference_gait(parameters)
    log = replay(trajectory, Simulation(command_period=1.0 / trajectory.rate, seed=seed,
                                        gains=gains, friction=friction))
    return trajectory, log, reference_walk_report(log, trajectory.metadata["planned_distance"])


def _json_safe(values: dict) -> dict:
    """``values`` with NaN (e.g. no fall time) as ``None``, since JSON has no NaN."""
    return {key: None if isinstance(value, float) and math.isnan(value) else value
            for key, value in values.items()}


def _parser() -> argparse.ArgumentParser:
    defaults = GaitParameters()
    parser = argparse.ArgumentParser(prog="hoap2-gait", description=__doc__.split("\n")[0])
    gait = parser.add_argument_group("gait (SI units)")
    options = {"n_steps": "--steps"}
    for f in fields(GaitParameters):
        flag = options.get(f.name, "--" + f.name.replace("_", "-"))
        gait.add_argument(flag, dest=f.name, type=type(getattr(defaults, f.name)),
                          default=getattr(defaults, f.name),
                          help=f"default {getattr(defaults, f.name)}")
    sim = parser.add_argument_group("simulation")
    sim.add_argument("--kp", type=float, default=DEFAULT_GAINS.kp, help="servo stiffness, N·m/rad")
    sim.add_argument("--kv", type=float, default=DEFAULT_GAINS.kv,
                     help="servo damping, N·m·s/rad")
    sim.add_argument("--friction", type=float, default=FRICTION)
    sim.add_argument("--seed", type=int, default=0)
    out = parser.add_argument_group("output")
    out.add_argument("--save-trajectory", metavar="NPZ", help="save the JointTrajectory here")
    out.add_argument("--save-log", metavar="NPZ", help="save the SensorLog here")
    out.add_argument("--json", action="store_true", help="print the figures as JSON")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        parameters = GaitParameters(**{f.name: getattr(args, f.name)
                                       for f in fields(GaitParameters)})
        gains = ServoGains(kp=args.kp, kv=args.kv)
        started = time.perf_counter()
        trajectory, log, report = walk(parameters, gains, args.friction, args.seed)
        elapsed = time.perf_counter() - started
        if args.save_trajectory:
            trajectory.save(args.save_trajectory)
        if args.save_log:
            log.save(args.save_log)
    except (Hoap2Error, ValueError, OSError) as exc:
        print(f"hoap2-gait: error: {exc}", file=sys.stderr)
        return ExitCode.ERROR
    except KeyboardInterrupt:
        print("hoap2-gait: interrupted, nothing saved", file=sys.stderr)
        return ExitCode.INTERRUPTED
    meta = trajectory.metadata
    if args.json:
        print(json.dumps({"report": _json_safe(report.as_dict()),
                          "peak_joint_speed": meta["peak_joint_speed"],
                          "peak_joint_speed_joint": meta["peak_joint_speed_joint"],
                          "gains": gains.as_dict(), "friction": args.friction,
                          "parameters": meta["parameters"],
                          "software_versions": meta["software_versions"]}, indent=2))
    else:
        print(f"hoap2-gait: {parameters.n_steps} steps of {parameters.step_length} m, "
              f"kp {gains.kp:g} kv {gains.kv:g}, friction {args.friction:g} "
              f"({elapsed:.1f} s to plan and simulate)")
        print(f"peak joint speed  {meta['peak_joint_speed']:.2f} rad/s "
              f"({meta['peak_joint_speed_joint']})")
        print(report.format())
        print(software_versions_line(meta["software_versions"]))
        for what, path in (("trajectory", args.save_trajectory), ("log", args.save_log)):
            if path:
                print(f"{what} saved to {path}")
    return ExitCode.FELL if report.fell else ExitCode.SUCCESS


if __name__ == "__main__":
    sys.exit(main())
