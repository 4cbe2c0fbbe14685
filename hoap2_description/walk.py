"""What a walk did, from its ``SensorLog``: the one fall rule and the one walk analysis.

A fall is a frame whose trunk pose is known and down (``trunk_down``): the simulation latches its
``fallen`` flag by the same rule over the same frames. A log without trunk poses (the physical
robot, or a simulated one that reports only what it would) falls by its IMU instead
(``imu_fall``: the accelerometer's low-passed gravity direction tilted past ``FALL_TILT``).
Steps are counted from the foot force sensors (a sole touching down after carrying less than
``CONTACT_FRACTION`` of the robot's weight), so the count means the same on the simulation and
on the physical robot. Distance, speed, drift and yaw need the trunk pose; they are NaN when a
frame lacks it. A walk that fell is measured up to its fall: what the robot does lying on the
floor (rolling, turning, its soles flapping) is not walking. ``is_stepping`` is the one rule for
whether a walk stepped at all.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hoap2_description.exceptions import InvalidLogError
from hoap2_description.sensors import SensorLog

FALL_HEIGHT = 0.12
"""m: the trunk (pelvis) origin below this height means a fall. It stands at 0.228 m at the home
pose and 0.18 m in a deep crouch (knees at 1.6 rad); lying on the floor it is below 0.07 m."""
FALL_TILT = np.radians(45)
"""rad: the trunk's z axis tilted further than this from vertical means a fall. The home pose
leans 0.09 rad; past 45° the centre of mass is far outside any support polygon the feet make."""

IMU_TIME_CONSTANT = 0.05
"""s: the time constant of the first-order low-pass applied to the accelerometer before its
direction is read as gravity's. Unfiltered, the trunk's own accelerations tilt it: a 40 N push
reads as 27° at once, the reference gait's steps up to 18°; filtered, the reference gait stays
below 16° on ``sim`` and ``sim-gap:0``…``5``, and pushed falls pass ``FALL_TILT`` 0.01–0.08 s
after the trunk-pose rule flags them (tests/hoap2_description/test_walk.py)."""

CONTACT_FRACTION = 0.1
"""A sole carrying more than this fraction of the mean total foot force is in contact."""

MIN_PHASE = 0.05
"""s: a contact or a lift shorter than this is a bounce or a scuff, not a step."""

STEPPING_LIFTED_SHARE = 0.10
"""A walk steps only if some sole is off the floor (single or no support) at least this share
of the measured time: a robot that shuffles or slides its soles has both on the floor."""
STEPPING_TOUCHDOWNS = 2
"""...and only with at least this many touch-downs per cycle of the motion (one per sole)."""


def trunk_down(base_pose: np.ndarray) -> bool:
    """Whether a (7,) trunk pose (x, y, z m; qx, qy, qz, qw) is fallen: below ``FALL_HEIGHT`` or
    tilted past ``FALL_TILT``."""
    qx, qy = base_pose[3], base_pose[4]
    cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)  # z component of the trunk's z axis
    return bool(base_pose[2] < FALL_HEIGHT or cos_tilt < np.cos(FALL_TILT))


def imu_tilt(log: SensorLog) -> np.ndarray:
    """(T,) rad: the angle between the trunk's z axis and gravity's direction as the
    accelerometer reads it (specific force, +z up when still), low-passed causally with
    ``IMU_TIME_CONSTANT`` (started at the first reading), so a run is judged as it goes."""
    from scipy.signal import lfilter

    period = log.command_period
    alpha = period / (IMU_TIME_CONSTANT + period)
    accel = np.asarray(log.accel, dtype=float)
    smooth = lfilter([alpha], [1.0, alpha - 1.0], accel, axis=0,
                     zi=(1.0 - alpha) * accel[:1])[0]
    norm = np.linalg.norm(smooth, axis=1)
    cos_tilt = np.divide(smooth[:, 2], norm, out=np.ones(len(norm)), where=norm > 0)
    return np.arccos(np.clip(cos_tilt, -1.0, 1.0))


def imu_fall(log: SensorLog) -> int | None:
    """Row of the first frame whose ``imu_tilt`` is past ``FALL_TILT``, None if there is none:
    the fall rule of a robot that reports no trunk pose. The foot forces are no rule of their
    own: lying on its back a fallen HOAP-2 still rests ~20 % of its weight on a sole, and
    where they do drop to zero the tilt has passed too."""
    if len(log) == 0:
        return None
    down = np.flatnonzero(imu_tilt(log) > FALL_TILT)
    return int(down[0]) if len(down) else None


def first_fall(log: SensorLog) -> int | None:
    """Row of the first fall, None if there is none: where some frame's trunk pose is known
    (finite), the first frame whose pose is known and down (``trunk_down``); in a log with no
    trunk pose at all, the IMU's (``imu_fall``)."""
    known = np.all(np.isfinite(log.base_pose), axis=1)
    if not known.any():
        return imu_fall(log)
    down = [k for k in np.flatnonzero(known) if trunk_down(log.base_pose[k])]
    return int(down[0]) if down else None


def slice_log(log: SensorLog, start: int, stop: int) -> SensorLog:
    """Rows [start, stop) of a log."""
    return dataclasses.replace(log, **{name: getattr(log, name)[start:stop]
                                       for name in SensorLog.ARRAYS})


def sole_contacts(log: SensorLog, period: float) -> np.ndarray:
    """(T, 2) whether the left and the right sole are on the floor, with bounces and scuffs
    shorter than ``MIN_PHASE`` merged into the phase around them. ``period``: s per row."""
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


@dataclass(frozen=True)
class WalkAnalysis:
    """Figures of one walk. SI units; angles in degrees (a user-facing summary).

    duration: s of log (its rows times the command period).
    fell: whether some frame is a fall (``first_fall``).
    fall_time: s of the first fallen frame, NaN if none.
    measured_duration: s of log the figures below cover: up to and including the first fallen
        frame, the whole log if none.
    distance: forward displacement of the trunk from the first frame to the last measured, in
        the robot's starting heading, m.
    lateral_drift: sideways (left) displacement in the same heading, m.
    yaw_drift_deg: heading change from the first frame to the last, degrees.
    max_yaw_deg: largest heading deviation from the start at any time, degrees.
    steps: touch-downs of either sole (``left_steps`` + ``right_steps``).
    walking_time: s from the first lift-off to the last touch-down.
    speed: ``distance / walking_time``, m/s (NaN without walking time).
    gyro_rms: (3,) RMS of the torso gyro per axis x/y/z over the log, rad/s.
    mean_foot_force, peak_foot_force: (2,) left/right summed sole force, N.
    double_support_fraction, single_support_fraction, no_support_fraction: share of the log
        with both, one or no soles in contact.
    """

    duration: float
    fell: bool
    fall_time: float
    measured_duration: float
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

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def lifted_fraction(self) -> float:
        """Share of the measured time some sole is off the floor (single or no support)."""
        return self.single_support_fraction + self.no_support_fraction

    def touchdowns_per_cycle(self, cycle_duration: float) -> float:
        """Touch-downs per ``cycle_duration`` s of measured time. A touch-down on the log's
        first row cannot be seen (no row before it), so one is allowed for that edge."""
        cycles = self.measured_duration / cycle_duration
        return (self.steps + 1) / cycles if cycles > 0 else 0.0


def is_stepping(walk: WalkAnalysis, cycle_duration: float) -> bool:
    """Whether ``walk`` stepped (a motion of ``cycle_duration`` s per cycle): some sole off the
    floor at least ``STEPPING_LIFTED_SHARE`` of the measured time and at least
    ``STEPPING_TOUCHDOWNS`` touch-downs per cycle (``WalkAnalysis.touchdowns_per_cycle``)."""
    return bool(walk.lifted_fraction >= STEPPING_LIFTED_SHARE
                and walk.touchdowns_per_cycle(cycle_duration) >= STEPPING_TOUCHDOWNS)


def analyse_walk(log: SensorLog) -> WalkAnalysis:
    """Measure the walk recorded in ``log`` (see ``WalkAnalysis``), up to its first fall;
    ``InvalidLogError`` for a log of fewer than 2 frames. The command period is the log's
    ``command_period`` metadata, else its first time step."""
    if len(log) < 2:
        raise InvalidLogError(f"the log has {len(log)} frames, a walk analysis needs at least 2")
    period = log.command_period
    whole = log
    fall = first_fall(log)
    log = slice_log(log, 0, len(log) if fall is None else max(fall + 1, 2))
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
    return WalkAnalysis(
        duration=float(whole.time[-1] - whole.time[0] + period),
        fell=fall is not None,
        fall_time=float("nan") if fall is None else float(log.time[fall]),
        measured_duration=float(log.time[-1] - log.time[0] + period),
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
    )
