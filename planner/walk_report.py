"""What a walk did, from its ``SensorLog``: distance, speed, steps, drift, fall, gyro, foot forces.

Steps are counted from the foot force sensors (a sole touching down after carrying less than
``CONTACT_FRACTION`` of the robot's weight), so the count means the same on the simulation and on
the physical robot. Distance, speed and drift need the trunk pose, which only a simulation (or
motion capture) knows; they are NaN otherwise.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hoap2_description.sensors import SensorLog
from planner.exceptions import InvalidLogError
from sim.simulation import trunk_down

CONTACT_FRACTION = 0.1
"""A sole carrying more than this fraction of the mean total foot force is in contact."""

MIN_PHASE = 0.05
"""s: a contact or a lift shorter than this is a bounce or a scuff, not a step."""


@dataclass(frozen=True)
class WalkReport:
    """Figures of one walk. SI units; angles in degrees (a user-facing summary).

    duration: s of log.   fell: whether the trunk went down (``sim.simulation.trunk_down``).
    fall_time: s of the first fallen frame, NaN if none.
    distance: forward (x) displacement of the trunk from the first frame to the last, m.
    lateral_drift: sideways (y) displacement, m.   yaw_drift_deg: heading change, degrees.
    max_yaw_deg: largest heading deviation from the start at any time, degrees.
    steps: touch-downs of either sole (``left_steps`` + ``right_steps``).
    walking_time: s from the first lift-off to the last touch-down.
    speed: ``distance / walking_time``, m/s.
    gyro_rms: (3,) RMS of the torso gyro per axis x/y/z over the log, rad/s.
    mean_foot_force, peak_foot_force: (2,) left/right summed sole force, N.
    double_support_fraction, single_support_fraction, no_support_fraction: share of the log
        with both, one or no soles in contact.
    planned_distance: m the trajectory's plan advanced, when known (else NaN).
    """

    duration: float
    fell: bool
    fall_time: float
    distance: float
    lateral_drift: float
    yaw_drift_deg: float
    max_yaw_deg: float
    steps: int
    left_steps: int
    right_steps: int
    walking_time: float
    speed: float
    gyro_rms: tuple[float, float, float]
    mean_foot_force: tuple[float, float]
    peak_foot_force: tuple[float, float]
    double_support_fraction: float
    single_support_fraction: float
    no_support_fraction: float
    planned_distance: float = float("nan")

    def as_dict(self) -> dict:
        return asdict(self)

    def format(self) -> str:
        """A human-readable summary, one figure a line."""
        fell = f"yes, at {self.fall_time:.2f} s" if self.fell else "no"
        planned = ("" if np.isnan(self.planned_distance)
                   else f" (planned {self.planned_distance:.3f} m)")
        return "\n".join([
            f"duration          {self.duration:.2f} s",
            f"fell              {fell}",
            f"steps             {self.steps} (left {self.left_steps}, right {self.right_steps})",
            f"distance          {self.distance:.3f} m{planned}",
            f"speed             {self.speed:.3f} m/s over {self.walking_time:.2f} s of walking",
            f"drift             yaw {self.yaw_drift_deg:+.2f}° (max {self.max_yaw_deg:.2f}°), "
            f"lateral {self.lateral_drift * 1000:+.1f} mm",
            "gyro RMS x/y/z    " + " / ".join(f"{v:.3f}" for v in self.gyro_rms) + " rad/s",
            f"foot force L/R    mean {self.mean_foot_force[0]:.1f} / "
            f"{self.mean_foot_force[1]:.1f} N, peak {self.peak_foot_force[0]:.1f} / "
            f"{self.peak_foot_force[1]:.1f} N",
            f"support           double {self.double_support_fraction:.0%}, single "
            f"{self.single_support_fraction:.0%}, none {self.no_support_fraction:.0%}",
        ])


def sole_contacts(log: SensorLog, period: float) -> np.ndarray:
    """(T, 2) whether the left and the right sole are on the floor, with bounces and scuffs
    shorter than ``MIN_PHASE`` merged into the phase around them."""
    forces = log.foot_force_totals
    contact = forces > CONTACT_FRACTION * forces.sum(axis=1).mean()
    shortest = max(1, round(MIN_PHASE / period))
    for side in range(2):
        column = contact[:, side]
        edges = np.flatnonzero(np.diff(column.astype(int))) + 1
        # Interior phases only: the first and the last are as long as the log lets them be.
        for start, stop in itertools.pairwise(edges):
            if stop - start < shortest:
                column[start:stop] = column[start - 1]
    return contact


def reference_walk_report(log: SensorLog, planned_distance: float = float("nan")) -> WalkReport:
    """Measure the walk recorded in ``log`` (see ``WalkReport``)."""
    if len(log) < 2:
        raise InvalidLogError(f"the log has {len(log)} frames, a walk report needs at least 2")
    period = float(log.metadata.get("command_period", log.time[1] - log.time[0]))
    forces = log.foot_force_totals
    contact = sole_contacts(log, period)
    touchdowns = [np.flatnonzero(np.diff(contact[:, side].astype(int)) == 1) + 1
                  for side in range(2)]
    liftoffs = [np.flatnonzero(np.diff(contact[:, side].astype(int)) == -1) + 1
                for side in range(2)]
    first_liftoff = min((lo[0] for lo in liftoffs if len(lo)), default=None)
    last_touchdown = max((td[-1] for td in touchdowns if len(td)), default=None)
    if first_liftoff is None or last_touchdown is None or last_touchdown <= first_liftoff:
        walking_time = 0.0
    else:
        walking_time = float(log.time[last_touchdown] - log.time[first_liftoff])

    down = np.flatnonzero([trunk_down(pose) for pose in log.base_pose])
    start, end = log.base_pose[0], log.base_pose[-1]
    known = np.all(np.isfinite(log.base_pose), axis=1)
    if known.all():
        yaw = np.unwrap(Rotation.from_quat(log.base_pose[:, 3:]).as_euler("ZYX")[:, 0])
        yaw_drift, max_yaw = np.degrees(yaw[-1] - yaw[0]), np.degrees(np.abs(yaw - yaw[0]).max())
        # Drift and distance in the robot's starting heading, so a robot set down turned
        # still reports forward as forward.
        heading = Rotation.from_euler("z", yaw[0])
        displacement = heading.inv().apply(np.r_[end[:3] - start[:3]])
        distance, lateral = float(displacement[0]), float(displacement[1])
    else:
        yaw_drift = max_yaw = distance = lateral = float("nan")
    n_contacts = contact.sum(axis=1)
    return WalkReport(
        duration=float(log.time[-1] - log.time[0] + period),
        fell=bool(len(down)) or bool(log.metadata.get("fallen", False)),
        fall_time=float(log.time[down[0]]) if len(down) else float("nan"),
        distance=distance,
        lateral_drift=lateral,
        yaw_drift_deg=float(yaw_drift),
        max_yaw_deg=float(max_yaw),
        steps=len(touchdowns[0]) + len(touchdowns[1]),
        left_steps=len(touchdowns[0]),
        right_steps=len(touchdowns[1]),
        walking_time=walking_time,
        speed=distance / walking_time if walking_time > 0 else float("nan"),
        gyro_rms=tuple(float(v) for v in log.gyro_rms()),
        mean_foot_force=tuple(float(v) for v in forces.mean(axis=0)),
        peak_foot_force=tuple(float(v) for v in forces.max(axis=0)),
        double_support_fraction=float(np.mean(n_contacts == 2)),
        single_support_fraction=float(np.mean(n_contacts == 1)),
        no_support_fraction=float(np.mean(n_contacts == 0)),
        planned_distance=float(planned_distance),
    )
