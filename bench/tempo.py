"""The tempo the servos allow (issue 14 item 3): for the reference gait and CMU 07_01 at scales
1.0 and 0.8, the peak joint speed of a run against the URDF limit (5 rad/s), and the shortest
cycle duration within that limit and an acceleration bound: evenly re-timed and time-optimal
(TOPP-RA), with and without the balance filter; TOPP-RA's solve time.

Peer in the same run: the source's own cycle duration, and the even re-timing against
TOPP-RA's on the same path. The issue measured peak speeds of 2.8 rad/s (3.4 after the filter)
for the reference gait and 8.5 (9.7) for CMU 07_01 at scale 1.0.

Run: ``python bench/tempo.py [--acceleration 50]``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core; set before numpy loads

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from hoap2_description.fileio import software_versions_line  # noqa: E402
from hoap2_description.joints import JOINT_NAMES  # noqa: E402
from planner.config import LearningConfig  # noqa: E402
from planner.pipeline import load_motion, prepare_motion  # noqa: E402
from planner.runner import Runner, scale_coords  # noqa: E402
from planner.tempo import (  # noqa: E402
    DEFAULT_ACCELERATION_LIMIT,
    TempoBound,
    commanded_cycle,
    even_feasible_duration,
    peak_joint_speed,
    toppra_feasible_duration,
)

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "mocap"
MOTIONS = {"reference gait": None, "CMU 07_01": DATA / "cmu_07_01_walk_iclone.bvh"}
SCALES = (1.0, 0.8)


def commanded_acceleration(cycle: np.ndarray, command_period: float) -> float:
    """rad/s², the peak |Δ²q| / Δt² of an (L, m) cycle's commands, taken periodically."""
    closed = np.vstack([cycle[-1:], cycle, cycle[:1]])
    return float(np.abs(np.diff(closed, 2, axis=0)).max() / command_period ** 2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--acceleration", type=float, default=DEFAULT_ACCELERATION_LIMIT,
                        help="the acceleration bound, rad/s² (default %(default)s)")
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    # the first TOPP-RA call imports toppra and its solver; keep that out of the solve times
    warm = np.column_stack([np.sin(np.linspace(0, 2 * np.pi, 100, endpoint=False))] * 2)
    toppra_feasible_duration(warm, JOINT_NAMES[:2], args.acceleration)
    print(f"limits: URDF speed limit 5 rad/s on every joint, acceleration bound "
          f"{args.acceleration:g} rad/s²; balance filter: LearningConfig() defaults; "
          "peak speed: of the whole run (8 cycles, hold and blend included)")
    print("even: uniform time scaling of the cycle's periodic spline (speed-bound / "
          "acceleration-bound durations); TOPP-RA: time-optimal, middle of three periods")
    print(f"{'motion':<15}{'scale':>6} {'filter':>6}  {'peak rad/s (joint)':<32}"
          f"{'a cmd':>7}{'source s':>9}{'even s':>8}{'(v / a)':>14}{'TOPP-RA s':>10}"
          f"{'solve ms':>9}  natural bound")
    config = LearningConfig()
    for motion, source in MOTIONS.items():
        trajectory, description = load_motion(source)
        setup = prepare_motion(trajectory, 3, description=description)
        period = setup.command_period
        source_duration = len(setup.cycle_q) * period
        for scale in SCALES:
            coords = scale_coords(setup.initial_coords, scale)
            subspace = setup.subspace.scaled(scale)
            for balance in (False, True):
                runner = Runner(LearningConfig(**{**vars(config), "balance": balance}),
                                period, contacts=setup.contacts)
                run = runner.coords_targets(subspace, coords)
                peak = peak_joint_speed(run.targets, period)
                path, path_names = commanded_cycle(runner, subspace, coords)
                even = even_feasible_duration(path, path_names, args.acceleration)
                optimal = toppra_feasible_duration(path, path_names, args.acceleration)
                bound = TempoBound.of("natural", source_duration, optimal.duration)
                fewest, most = bound.command_periods(period)
                print(f"{motion:<15}{scale:>6.1f} {'on' if balance else 'off':>6}  "
                      f"{peak.worst_speed:>5.2f} ({peak.worst_joint})".ljust(62)
                      + f"{commanded_acceleration(path, period):>7.0f}"
                      f"{source_duration:>9.2f}{even.duration:>8.2f}"
                      f"{f'({even.velocity_bound:.2f} / {even.acceleration_bound:.2f})':>14}"
                      f"{optimal.duration:>10.2f}{1e3 * optimal.solve_s:>9.0f}  "
                      f"{fewest}–{most} commands", flush=True)


if __name__ == "__main__":
    main()
