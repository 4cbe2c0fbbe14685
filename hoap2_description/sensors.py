"""What a robot reports: one ``SensorFrame`` per command period, collected in a ``SensorLog``.

Foot forces: 8 vertical force sensors, four per sole at its corners (HOAP-3's layout), in the
order of ``FOOT_SENSOR_NAMES`` and at ``FOOT_SENSOR_POSITIONS``; each N, positive when the sole
presses on the floor.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hoap2_description.exceptions import FileFormatError, SensorLogError
from hoap2_description.fileio import load_archive, require, save_archive
from hoap2_description.geometry import FOOT_SENSOR_SPAN

FOOT_SENSOR_NAMES: tuple[str, ...] = tuple(
    f"{side}_foot_{corner}"
    for side in ("left", "right")
    for corner in ("front_left", "front_right", "back_left", "back_right")
)

_CORNER_SIGNS = {"front": 1.0, "back": -1.0, "left": 1.0, "right": -1.0}


def _sensor_position(name: str) -> tuple[float, float]:
    along, across = name.split("_foot_")[1].split("_")
    return (_CORNER_SIGNS[along] * FOOT_SENSOR_SPAN[0] / 2,
            _CORNER_SIGNS[across] * FOOT_SENSOR_SPAN[1] / 2)


FOOT_SENSOR_POSITIONS: np.ndarray = np.array([_sensor_position(n) for n in FOOT_SENSOR_NAMES])
"""(8, 2) x, y of each sole force sensor in its own sole frame (x forward, y left), m, in
``FOOT_SENSOR_NAMES`` order. HOAP-3's layout (``../shared/reference/hoap2.md``; no HOAP-2
figures are public): a rectangle of 83 mm along x by 47 mm across, centred on the sole frame, so
each sensor sits at (±41.5, ±23.5) mm. The simulation's contact pads stand here, and the
planner's centre of pressure is taken over these points."""
FOOT_SENSOR_POSITIONS.flags.writeable = False

KIND = "SensorLog"


@dataclass
class SensorFrame:
    """One reading of the robot's sensors.

    time: s since the robot was connected (the robot's clock).
    q: (J,) measured joint angles, rad, in the robot's ``joint_names`` order.
    gyro: (3,) angular velocity of the torso (``imu`` frame), rad/s.
    accel: (3,) specific force at ``imu`` (gravity included, +z up when still), m/s².
    foot_forces: (8,) sole force sensors in ``FOOT_SENSOR_NAMES`` order, N.
    base_pose: (7,) trunk pose in the world (x, y, z m; qx, qy, qz, qw) where the backend knows
        it (simulation, motion capture), else NaN.
    """

    time: float
    q: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    foot_forces: np.ndarray
    base_pose: np.ndarray = field(default_factory=lambda: np.full(7, np.nan))


@dataclass
class SensorLog:
    """A sequence of commands and the readings that followed them.

    joint_names: columns of ``q_cmd`` and ``q``.
    time: (T,) s.
    q_cmd: (T, J) joint targets sent during each period, rad (after the safety layer).
    q: (T, J) measured joint angles, rad.
    gyro: (T, 3) rad/s.   accel: (T, 3) m/s².   foot_forces: (T, 8) N.
    base_pose: (T, 7) as in ``SensorFrame``; NaN where unknown.
    metadata: backend, command period, gains, seed, software versions, ...

    Construction checks every shape against T and J and that ``time`` never decreases.
    """

    joint_names: tuple[str, ...]
    time: np.ndarray
    q_cmd: np.ndarray
    q: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    foot_forces: np.ndarray
    base_pose: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    ARRAYS = ("time", "q_cmd", "q", "gyro", "accel", "foot_forces", "base_pose")

    def __post_init__(self) -> None:
        """Arrays as float; raises ``SensorLogError`` naming the field whose shape is wrong."""
        self.joint_names = tuple(self.joint_names)
        for name in self.ARRAYS:
            setattr(self, name, np.asarray(getattr(self, name), dtype=float))
        n_rows = self.time.shape[0] if self.time.ndim else 0
        n_joints = len(self.joint_names)
        if self.q.ndim == 2 and self.q.shape[1] != n_joints:
            raise SensorLogError(f"field 'joint_names' has {n_joints} names, expected "
                                 f"{self.q.shape[1]} (the columns of 'q')")
        expected = {"time": (n_rows,), "q_cmd": (n_rows, n_joints), "q": (n_rows, n_joints),
                    "gyro": (n_rows, 3), "accel": (n_rows, 3),
                    "foot_forces": (n_rows, len(FOOT_SENSOR_NAMES)), "base_pose": (n_rows, 7)}
        for name, shape in expected.items():
            found = getattr(self, name).shape
            if found != shape:
                raise SensorLogError(
                    f"field '{name}' has shape {found}, expected {shape} (T = {n_rows} rows as "
                    f"'time', J = {n_joints} as 'joint_names')")
        backwards = np.flatnonzero(~(np.diff(self.time) >= 0))
        if len(backwards):
            row = backwards[0] + 1
            raise SensorLogError(
                f"field 'time' decreases at row {row} ({self.time[row - 1]} -> "
                f"{self.time[row]} s), expected non-decreasing times")

    @classmethod
    def from_frames(cls, joint_names, commands, frames: list[SensorFrame],
                    metadata: dict[str, Any] | None = None) -> SensorLog:
        """Stack per-period commands ((J,) each) and the frames read after them."""
        def stack(values, width: int) -> np.ndarray:
            array = np.array(values, dtype=float)
            return array.reshape(0, width) if array.size == 0 else array

        n_joints = len(joint_names)
        return cls(
            joint_names=tuple(joint_names),
            time=np.array([f.time for f in frames], dtype=float),
            q_cmd=stack(commands, n_joints),
            q=stack([f.q for f in frames], n_joints),
            gyro=stack([f.gyro for f in frames], 3),
            accel=stack([f.accel for f in frames], 3),
            foot_forces=stack([f.foot_forces for f in frames], len(FOOT_SENSOR_NAMES)),
            base_pose=stack([f.base_pose for f in frames], 7),
            metadata=dict(metadata or {}),
        )

    def __len__(self) -> int:
        return len(self.time)

    @property
    def command_period(self) -> float:
        """s between two rows: the ``command_period`` the log was recorded with (metadata), else
        its first time step; ``SensorLogError`` when a log of one row does not say."""
        if "command_period" in self.metadata:
            return float(self.metadata["command_period"])
        if len(self) < 2:
            raise SensorLogError(f"a log of {len(self)} rows without command_period metadata: "
                                 "its command period cannot be told")
        return float(self.time[1] - self.time[0])

    @property
    def foot_force_totals(self) -> np.ndarray:
        """(T, 2) summed force under the left and the right sole, N."""
        return self.foot_forces.reshape(-1, 2, 4).sum(axis=2)

    def gyro_rms(self) -> np.ndarray:
        """(3,) RMS of the gyro per axis over the log, rad/s."""
        return np.sqrt(np.mean(self.gyro**2, axis=0))

    def save(self, path: str | os.PathLike) -> Path:
        arrays = {"joint_names": np.array(self.joint_names)}
        arrays.update({name: getattr(self, name) for name in self.ARRAYS})
        return save_archive(path, KIND, arrays, self.metadata)

    @classmethod
    def load(cls, path: str | os.PathLike) -> SensorLog:
        arrays, metadata = load_archive(path, KIND)
        require(arrays, path, "joint_names", *cls.ARRAYS)
        try:
            return cls(joint_names=tuple(str(n) for n in np.atleast_1d(arrays["joint_names"])),
                       metadata=metadata, **{name: arrays[name] for name in cls.ARRAYS})
        except SensorLogError as exc:
            raise FileFormatError(f"{path}: {exc}") from None
