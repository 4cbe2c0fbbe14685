"""The reference gait: how long it takes to generate, and how it walks in the simulation.

Generation: ``generate_reference_gait`` for the default 20 steps (placo footsteps + LIPM/ZMP
walk pattern generator + kinematics solver at 100 Hz), median of --repeats runs, wall-clock and
process time. Walk: the default gait replayed open-loop in MuJoCo at the default servo gains
(kp 300 / kv 3) and, as the peer in the same run, at measured-notes' softer kp 100 / kv 2:
distance, speed, steps, drift, gyro RMS, and the foot-force profile over the stance phase
(mean force under the back and the front sensor pairs, in five bins from touch-down to
lift-off, averaged over the stance phases of both soles).

    python bench/reference_gait.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time

import numpy as np

from hoap2_description.fileio import software_versions_line
from hoap2_description.sensors import FOOT_SENSOR_NAMES, SensorLog
from hoap2_description.walk import sole_contacts
from planner.gait_cli import replay
from planner.reference_gait import generate_reference_gait
from planner.walk_report import reference_walk_report
from sim.model import ServoGains
from sim.simulation import Simulation

GAINS = {"default kp 300 / kv 3": ServoGains(kp=300.0, kv=3.0),
         "peer    kp 100 / kv 2": ServoGains(kp=100.0, kv=2.0)}
BINS = 5


def stance_profile(log: SensorLog) -> np.ndarray:
    """(BINS, 2) mean force, N, under the back and the front sensors of a sole in stance, over
    the normalised stance phase (touch-down to lift-off), both soles' stance phases pooled."""
    contact = sole_contacts(log, log.command_period)
    profiles = []
    for side, name in enumerate(("left", "right")):
        front = [i for i, s in enumerate(FOOT_SENSOR_NAMES) if s.startswith(f"{name}_foot_front")]
        back = [i for i, s in enumerate(FOOT_SENSOR_NAMES) if s.startswith(f"{name}_foot_back")]
        edges = np.flatnonzero(np.diff(contact[:, side].astype(int)))
        # A stance phase here runs from a touch-down to the next lift-off (walking only).
        for down, up in itertools.pairwise(edges):
            if contact[down + 1, side] and up - down >= BINS:
                phase = np.array_split(np.arange(down + 1, up + 1), BINS)
                profiles.append([[log.foot_forces[b][:, back].sum(axis=1).mean(),
                                  log.foot_forces[b][:, front].sum(axis=1).mean()]
                                 for b in phase])
    return np.mean(profiles, axis=0) if profiles else np.full((BINS, 2), np.nan)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(software_versions_line(), flush=True)

    walls, cpus = [], []
    for _ in range(args.repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        trajectory = generate_reference_gait()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    meta = trajectory.metadata
    print(f"generate_reference_gait, 20 steps, {trajectory.n_frames} frames "
          f"({trajectory.duration:.2f} s): median {statistics.median(walls) * 1e3:.0f} ms wall, "
          f"{statistics.median(cpus) * 1e3:.0f} ms CPU over {args.repeats} runs")
    print(f"peak joint speed {meta['peak_joint_speed']:.2f} rad/s "
          f"({meta['peak_joint_speed_joint']}, limit 5 rad/s); worst sole tracking "
          f"{meta['max_foot_tracking_error'] * 1e3:.4f} mm; planned distance "
          f"{meta['planned_distance']:.3f} m")
    for label, gains in GAINS.items():
        wall = time.perf_counter()
        log = replay(trajectory, Simulation(gains=gains))
        wall = time.perf_counter() - wall
        report = reference_walk_report(log, meta["planned_distance"])
        print(f"\n== {label}: simulated {report.duration:.1f} s in {wall:.2f} s "
              f"(real-time factor {report.duration / wall:.0f}x)")
        print(report.format())
        profile = stance_profile(log)
        print("stance profile, touch-down -> lift-off, back / front sensors, N: "
              + "  ".join(f"{b:.0f}/{f:.0f}" for b, f in profile))


if __name__ == "__main__":
    main()
