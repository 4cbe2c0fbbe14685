"""``JointTrajectory``: a timed sequence of HOAP-2 configurations, the currency between stages.

Produced by ``retarget`` (from mocap) and by the planner's reference gait; consumed by
``eigenpose``, the planner and the robot backends. Saved as one ``.npz`` archive
(see ``hoap2_description.fileio``) and exported to, and read back from, CSV (``to_csv``,
``from_csv``).
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hoap2_description.configuration import QUATERNION_NORM_TOLERANCE
from hoap2_description.exceptions import FileFormatError, InvalidTrajectoryError
from hoap2_description.fileio import atomic_write_bytes, load_archive, require, save_archive
from hoap2_description.joints import JOINT_NAMES, index_of

KIND = "JointTrajectory"
TIME_COLUMN = "time"
ROOT_COLUMNS = ("root_x", "root_y", "root_z", "root_qx", "root_qy", "root_qz", "root_qw")
"""CSV columns of ``base_pose``: trunk position, m, then its quaternion x, y, z, w."""


@dataclass
class JointTrajectory:
    """A joint trajectory sampled at a constant rate.

    joint_names: names of the columns of ``q`` (any subset of HOAP-2's joints, any order).
    rate: samples per second, Hz.
    q: (T, J) joint angles, rad.
    base_pose: (T, 7) floating-base pose of ``trunk`` in the world: position (x, y, z) in m,
        then the orientation quaternion (qx, qy, qz, qw), Pinocchio's order; finite, and unit
        to ``QUATERNION_NORM_TOLERANCE``. ``None`` when the base is not known (e.g. joint
        targets only).
    marker_names: names of the columns of ``marker_residuals`` (retargeting only).
    marker_residuals: (T, K) distance between each target and its robot point, m at human
        scale; NaN where the target was missing in that frame.
    metadata: parameters, software versions and provenance that produced the trajectory.
    """

    joint_names: tuple[str, ...]
    rate: float
    q: np.ndarray
    base_pose: np.ndarray | None = None
    marker_names: tuple[str, ...] = ()
    marker_residuals: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.joint_names = tuple(self.joint_names)
        self.marker_names = tuple(self.marker_names)
        self.q = np.asarray(self.q, dtype=float)
        if self.q.ndim != 2 or self.q.shape[1] != len(self.joint_names):
            raise InvalidTrajectoryError(
                f"q has shape {self.q.shape}, expected (T, {len(self.joint_names)}) "
                "for the joint names given"
            )
        if len(set(self.joint_names)) != len(self.joint_names):
            raise InvalidTrajectoryError("joint_names has duplicates")
        try:
            index_of(self.joint_names)
        except KeyError as exc:
            raise InvalidTrajectoryError(str(exc.args[0])) from None
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise InvalidTrajectoryError(f"rate is {self.rate}, expected a positive number of Hz")
        if not np.all(np.isfinite(self.q)):
            bad = np.argwhere(~np.isfinite(self.q))[0]
            raise InvalidTrajectoryError(
                f"q is not finite at frame {bad[0]}, joint '{self.joint_names[bad[1]]}'"
            )
        if self.base_pose is not None:
            self.base_pose = np.asarray(self.base_pose, dtype=float)
            if self.base_pose.shape != (len(self.q), 7):
                raise InvalidTrajectoryError(
                    f"base_pose has shape {self.base_pose.shape}, expected ({len(self.q)}, 7)"
                )
            _check_base_pose(self.base_pose)
        if self.marker_residuals is not None:
            self.marker_residuals = np.asarray(self.marker_residuals, dtype=float)
            if self.marker_residuals.shape != (len(self.q), len(self.marker_names)):
                raise InvalidTrajectoryError(
                    f"marker_residuals has shape {self.marker_residuals.shape}, expected "
                    f"({len(self.q)}, {len(self.marker_names)})"
                )

    @property
    def n_frames(self) -> int:
        return len(self.q)

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, s."""
        return (self.n_frames - 1) / self.rate

    @property
    def time(self) -> np.ndarray:
        """(T,) sample times from 0, s."""
        return np.arange(self.n_frames) / self.rate

    def select(self, names: tuple[str, ...] | list[str]) -> np.ndarray:
        """(T, len(names)) columns of ``q`` for ``names``; a joint not in the trajectory raises."""
        position = {n: i for i, n in enumerate(self.joint_names)}
        missing = [n for n in names if n not in position]
        if missing:
            raise InvalidTrajectoryError(f"trajectory has no joint(s) {', '.join(missing)}")
        return self.q[:, [position[n] for n in names]]

    def full(self, fill: np.ndarray | None = None) -> np.ndarray:
        """(T, 25) angles in the canonical order; joints not in the trajectory take ``fill``
        (a (25,) pose, rad; zeros when omitted)."""
        out = np.tile(np.zeros(len(JOINT_NAMES)) if fill is None else np.asarray(fill, float),
                      (self.n_frames, 1))
        out[:, index_of(self.joint_names)] = self.q
        return out

    def slice(self, start: int, stop: int) -> JointTrajectory:
        """Frames ``start`` to ``stop`` (exclusive), as a new trajectory."""
        def cut(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[start:stop]
        return JointTrajectory(self.joint_names, self.rate, self.q[start:stop],
                               cut(self.base_pose), self.marker_names,
                               cut(self.marker_residuals), dict(self.metadata))

    def save(self, path: str | os.PathLike) -> Path:
        """Write the archive (``.npz``) atomically."""
        arrays = {"joint_names": np.array(self.joint_names), "rate": np.array(self.rate),
                  "q": self.q}
        if self.base_pose is not None:
            arrays["base_pose"] = self.base_pose
        if self.marker_residuals is not None:
            arrays["marker_names"] = np.array(self.marker_names)
            arrays["marker_residuals"] = self.marker_residuals
        return save_archive(path, KIND, arrays, self.metadata)

    @classmethod
    def load(cls, path: str | os.PathLike) -> JointTrajectory:
        arrays, metadata = load_archive(path, KIND)
        require(arrays, path, "joint_names", "rate", "q")
        try:
            return cls(
                joint_names=tuple(str(n) for n in arrays["joint_names"]),
                rate=float(arrays["rate"]),
                q=arrays["q"],
                base_pose=arrays.get("base_pose"),
                marker_names=tuple(str(n) for n in arrays.get("marker_names", ())),
                marker_residuals=arrays.get("marker_residuals"),
                metadata=metadata,
            )
        except InvalidTrajectoryError as exc:
            raise InvalidTrajectoryError(f"{path}: {exc}") from None

    def to_csv(self, path: str | os.PathLike, degrees: bool = False) -> Path:
        """CSV, one row per frame, written atomically. Header: ``time`` (s), then with a base
        pose ``ROOT_COLUMNS`` (trunk position, m; quaternion x, y, z, w), then the joint names
        (angles in rad, or degrees with ``degrees``)."""
        text = io.StringIO()
        writer = csv.writer(text)
        root = () if self.base_pose is None else ROOT_COLUMNS
        writer.writerow([TIME_COLUMN, *root, *self.joint_names])
        angles = np.degrees(self.q) if degrees else self.q
        values = angles if self.base_pose is None else np.hstack([self.base_pose, angles])
        for t, row in zip(self.time, values, strict=True):
            writer.writerow([f"{t:.9g}", *(f"{v:.10g}" for v in row)])
        return atomic_write_bytes(path, text.getvalue().encode())

    @classmethod
    def from_csv(cls, path: str | os.PathLike, degrees: bool = False) -> JointTrajectory:
        """The trajectory of a ``to_csv`` file (angles in degrees with ``degrees``). The rate
        comes from the time column, which must be uniform; errors name the file, and the row
        and column where they can."""
        path = Path(path)
        with path.open(newline="") as stream:
            rows = list(csv.reader(stream))
        if len(rows) < 3 or not rows[0] or rows[0][0] != TIME_COLUMN:
            raise FileFormatError(f"{path}: expected a header starting with '{TIME_COLUMN}' "
                                  "and at least 2 rows of values")
        header = rows[0]
        root = len(ROOT_COLUMNS) if tuple(header[1:1 + len(ROOT_COLUMNS)]) == ROOT_COLUMNS else 0
        values = np.empty((len(rows) - 1, len(header)))
        for r, row in enumerate(rows[1:], start=2):
            if len(row) != len(header):
                raise FileFormatError(f"{path}: row {r} has {len(row)} values, expected "
                                      f"{len(header)} (one per header column)")
            try:
                values[r - 2] = [float(v) for v in row]
            except ValueError:
                column = next(c for c, v in enumerate(row) if not _is_number(v))
                raise FileFormatError(f"{path}: row {r}, column '{header[column]}' is "
                                      f"'{row[column]}', expected a number") from None
        steps = np.diff(values[:, 0])
        if steps.min() <= 0 or np.ptp(steps) > 1e-6 * max(1.0, values[-1, 0]):
            raise FileFormatError(f"{path}: column '{TIME_COLUMN}' is not uniformly spaced "
                                  "increasing seconds")
        angles = values[:, 1 + root:]
        try:
            return cls(tuple(header[1 + root:]), (len(values) - 1) / (values[-1, 0] - values[0, 0]),
                       np.radians(angles) if degrees else angles,
                       values[:, 1:1 + root] if root else None)
        except InvalidTrajectoryError as exc:
            raise InvalidTrajectoryError(f"{path}: {exc}") from None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_base_pose(base_pose: np.ndarray) -> None:
    """Raise naming the first frame whose (T, 7) base pose is not finite or not unit."""
    finite = np.all(np.isfinite(base_pose), axis=1)
    if not finite.all():
        frame = int(np.argmin(finite))
        raise InvalidTrajectoryError(
            f"base_pose is not finite at frame {frame}: {base_pose[frame]}")
    norms = np.linalg.norm(base_pose[:, 3:], axis=1)
    off = np.abs(norms - 1.0) > QUATERNION_NORM_TOLERANCE
    if off.any():
        frame = int(np.argmax(off))
        raise InvalidTrajectoryError(
            f"base_pose quaternion (qx, qy, qz, qw) at frame {frame} is {base_pose[frame, 3:]} "
            f"with norm {norms[frame]:.9g}, expected a unit quaternion "
            f"(±{QUATERNION_NORM_TOLERANCE:g})")


def minimum_jerk_profile(n: int) -> np.ndarray:
    """(n,) blend weights from 0 to 1 over n frames, both ends excluded (they are frames of
    their own), with minimum-jerk timing 10τ³ − 15τ⁴ + 6τ⁵."""
    tau = np.arange(1, n + 1) / (n + 1)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)
