"""``hoap2-sim``: replay a joint trajectory on the simulated HOAP-2 and summarise what it felt.

    hoap2-sim                         # hold the home pose for 10 s
    hoap2-sim walk.npz --log out.npz  # replay a JointTrajectory, save the SensorLog

The trajectory is resampled (linearly) to the command rate; joints it lacks hold the home pose;
the robot starts in its first frame with the soles on the floor, settled for ``--settle`` s.
A base pose in the trajectory is not used: the physics decides where the trunk goes. A replay
that falls is measured up to the fall. Exit status (``hoap2_description.exitcodes``): 0 done (a
fall is reported, not an error), 1 bad input or an error, 2 usage, 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from hoap2_description.exceptions import Hoap2Error
from hoap2_description.exitcodes import ExitCode
from hoap2_description.fileio import software_versions, software_versions_line
from hoap2_description.poses import home_pose
from hoap2_description.sensors import SensorLog
from hoap2_description.trajectory import JointTrajectory
from hoap2_description.walk import analyse_walk
from sim.exceptions import SimulationParameterError
from sim.model import ServoGains
from sim.simulation import Simulation


def command_targets(trajectory: JointTrajectory, command_period: float) -> np.ndarray:
    """(T, 25) targets, rad, one per command period over the trajectory's duration."""
    q = trajectory.full(fill=home_pose())
    times = np.arange(0.0, trajectory.duration + 1e-9, command_period)
    return np.column_stack([np.interp(times, trajectory.time, column) for column in q.T])


def summary(log: SensorLog) -> dict[str, float | bool | list[float] | dict[str, str]]:
    """What a replay did (``hoap2_description.walk.analyse_walk``): duration s, fall and its time
    s (NaN if none), and up to the fall (``measured_duration`` s): base drift m (horizontal) and
    yaw drift deg from the first frame to the last measured, gyro RMS per axis rad/s, mean
    summed foot force left/right N; and the software versions the log was recorded with (this
    process's if the log does not say)."""
    walk = analyse_walk(log)
    return {
        "duration": walk.duration,
        "fell": walk.fell,
        "fall_time": walk.fall_time,
        "measured_duration": walk.measured_duration,
        "base_drift": float(np.hypot(walk.distance, walk.lateral_drift)),
        "yaw_drift_deg": walk.yaw_drift_deg,
        "gyro_rms": list(walk.gyro_rms),
        "mean_foot_force": list(walk.mean_foot_force),
        "software_versions": log.metadata.get("software", software_versions()),
    }


def format_summary(values: dict) -> str:
    fell = (f"yes, at {values['fall_time']:.2f} s (figures below up to the fall)"
            if values["fell"] else "no")
    gyro = " / ".join(f"{v:.3f}" for v in values["gyro_rms"])
    left, right = values["mean_foot_force"]
    return "\n".join([
        f"duration        {values['duration']:.2f} s",
        f"fell            {fell}",
        f"base drift      {values['base_drift'] * 1000:.1f} mm, "
        f"yaw {values['yaw_drift_deg']:+.2f}°",
        f"gyro RMS x/y/z  {gyro} rad/s",
        f"foot force L/R  {left:.1f} / {right:.1f} N (mean)",
        software_versions_line(values["software_versions"]),
    ])


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hoap2-sim", description=__doc__.split("\n")[0])
    parser.add_argument("trajectory", nargs="?",
                        help="JointTrajectory .npz to replay (default: hold the home pose)")
    parser.add_argument("--hold", type=float, default=10.0,
                        help="seconds to hold the home pose when no trajectory is given")
    parser.add_argument("--log", help="save the SensorLog to this .npz file")
    parser.add_argument("--kp", type=float, default=ServoGains.kp, help="servo stiffness, N·m/rad")
    parser.add_argument("--kv", type=float, default=ServoGains.kv, help="servo damping, N·m·s/rad")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the sensor noise, recorded in the log (hoap2-sim "
                             "adds no noise, so the log does not depend on it)")
    parser.add_argument("--settle", type=float, default=0.5,
                        help="seconds to settle in the first pose before the clock starts")
    args = parser.parse_args(argv)
    try:
        if args.log and not args.log.endswith(".npz"):
            raise SimulationParameterError(f"--log {args.log}: expected a file name ending in .npz")
        simulation = Simulation(seed=args.seed, gains=ServoGains(kp=args.kp, kv=args.kv))
        if args.trajectory is None:
            if not args.hold > 0:
                raise SimulationParameterError(
                    f"--hold is {args.hold}, expected a positive number of seconds")
            steps = round(args.hold / simulation.command_period)
            targets = np.tile(home_pose(), (steps, 1))
            source = "home pose"
        else:
            targets = command_targets(JointTrajectory.load(args.trajectory),
                                      simulation.command_period)
            source = args.trajectory
        simulation.reset(targets[0], settle=args.settle)
        log = simulation.run(targets, {"source": str(source)}, progress=sys.stderr.isatty())
        print(f"hoap2-sim: {source}, kp {args.kp:g} kv {args.kv:g}")
        print(format_summary(summary(log)))
        if args.log:
            print(f"log saved to {log.save(args.log)}")
    except (Hoap2Error, OSError) as exc:
        print(f"hoap2-sim: error: {exc}", file=sys.stderr)
        return ExitCode.ERROR
    except KeyboardInterrupt:
        print("hoap2-sim: interrupted, nothing saved", file=sys.stderr)
        return ExitCode.INTERRUPTED
    return ExitCode.SUCCESS


if __name__ == "__main__":
    sys.exit(main())
