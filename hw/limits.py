"""Joint limits and the two rules every command obeys: stay in range, move no faster than allowed.

Shared by the host-side safety layer (``hw.safety.SafeRobot``) and the robot-side bridge
(``hw.bridge``) so that both apply exactly the same arithmetic, independently of each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hoap2_description.joints import JOINTS
from hw.exceptions import CommandShapeError, NonFiniteCommandError


@dataclass(frozen=True)
class LimitResult:
    """A command after the limits: ``q`` (J,) rad and whether either rule changed it."""

    q: np.ndarray
    position_clamped: bool
    velocity_clamped: bool


@dataclass(frozen=True)
class JointLimits:
    """Position and speed limits of a set of joints.

    joint_names: (J,) names, the order of every array here.
    lower, upper: (J,) position limits, rad.
    velocity: (J,) speed limits, rad/s (> 0).
    """

    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray

    def __post_init__(self):
        n = len(self.joint_names)
        for name in ("lower", "upper", "velocity"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (n,) or not np.all(np.isfinite(value)):
                raise ValueError(f"JointLimits.{name}: expected {n} finite values, got {value}")
            object.__setattr__(self, name, value)
        if np.any(self.lower > self.upper) or np.any(self.velocity <= 0):
            raise ValueError("JointLimits: need lower <= upper and velocity > 0 for every joint")

    @classmethod
    def for_joints(cls, joint_names) -> JointLimits:
        """The HOAP-2's own limits (``hoap2_description.joints``) for ``joint_names``."""
        by_name = {j.name: j for j in JOINTS}
        unknown = [n for n in joint_names if n not in by_name]
        if unknown:
            raise KeyError(f"unknown HOAP-2 joint(s): {', '.join(unknown)}")
        specs = [by_name[n] for n in joint_names]
        return cls(tuple(joint_names), np.array([s.lower for s in specs]),
                   np.array([s.upper for s in specs]), np.array([s.velocity for s in specs]))

    def validate(self, q_target) -> np.ndarray:
        """``q_target`` as a (J,) float array; raises on a wrong size, NaN or inf."""
        n = len(self.joint_names)
        try:
            q = np.asarray(q_target, dtype=float)
        except (TypeError, ValueError) as error:
            raise CommandShapeError(f"joint targets: expected {n} numbers, got {q_target!r}") \
                from error
        if q.shape != (n,):
            raise CommandShapeError(f"joint targets: expected shape ({n},), got {q.shape}")
        bad = ~np.isfinite(q)
        if np.any(bad):
            names = ", ".join(self.joint_names[i] for i in np.flatnonzero(bad))
            raise NonFiniteCommandError(f"joint targets: NaN or inf for {names}")
        return q

    def clip(self, q: np.ndarray) -> np.ndarray:
        """``q`` (J,) rad clamped into [lower, upper]."""
        return np.clip(q, self.lower, self.upper)

    def limit(self, q_target: np.ndarray, q_previous: np.ndarray, dt: float) -> LimitResult:
        """Clamp a valid target into range, then to at most ``velocity * dt`` from ``q_previous``.

        The result lies between the clamped target and ``q_previous``: when ``q_previous`` is in
        range (callers start from a clipped pose), every result is in range and within speed.
        """
        # np.minimum/np.maximum: a fraction of np.clip's overhead, which counts at 1 kHz.
        in_range = np.minimum(np.maximum(q_target, self.lower), self.upper)
        max_step = self.velocity * dt
        q = np.minimum(np.maximum(in_range, q_previous - max_step), q_previous + max_step)
        return LimitResult(q, bool((in_range != q_target).any()), bool((q != in_range).any()))
