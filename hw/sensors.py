"""What a robot reports: one ``SensorFrame`` per command period, collected in a ``SensorLog``.

Foot forces: 8 vertical force sensors, four per sole at its corners (HOAP-3's layout), in the
order of ``FOOT_SENSOR_NAMES``; each N, positive when the sole presses on the floor.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hoap2_description.exceptions import FileFormatError
from hoap2_description.fileio import load_archive, require, save_archive

FOOT_SENSOR_NAMES: tuple[str, ...] = tuple(
    f"{side}_foot_{corner}"
    for side in ("left", "right")
    for corner in ("front_left", "front_right", "back_left", "back_right")
)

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

    @classmethod
    def from_frames(cls, joint_names, commands, frames: list[SensorFrame],
                    metadata: dict[str, Any] | None = None) -> SensorLog:
        """Stack per-period commands ((J,) each) and the frames read after them."""
        n_joints = len(joint_names)
        return cls(
            joint_names=tuple(joint_names),
            time=np.array([f.time for f in frames], dtype=float),
            q_cmd=np.asarray(commands, dtype=float).reshape(len(frames), n_joints),
            q=np.array([f.q for f in frames], dtype=float).reshape(len(frames), n_joints),
            gyro=np.array([f.gyro for f in frames], dtype=float).reshape(len(frames), 3),
            accel=np.array([f.accel for f in frames], dtype=float).reshape(len(frames), 3),
            foot_forces=np.array([f.foot_forces for f in frames], float).reshape(len(frames), 8),
            base_pose=np.array([f.base_pose for f in frames], float).reshape(len(frames), 7),
            metadata=dict(metadata or {}),
        )

    def __len__(self) -> int:
        return len(self.time)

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
        log = cls(joint_names=tuple(str(n) for n in arrays["joint_names"]),
                  metadata=metadata, **{name: arrays[name] for name in cls.ARRAYS})
        n = len(log.time)
        for name in cls.ARRAYS:
            if len(getattr(log, name)) != n:
                raise FileFormatError(f"{path}: field '{name}' has {len(getattr(log, name))} "
                                      f"rows, expected {n} (as 'time')")
        return log
