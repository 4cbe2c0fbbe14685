"""Objectives Γ(s) over predicted states (thesis eq 4.6) and their composition (§7.8).

Every objective maps (K, S) predicted states to (K,) costs, lower is better, and describes
itself for a plan's metadata. Objectives add (``a + b``) and scale (``2.0 * a``).

Which gyro axis is the thesis's "vertical" one: the thesis weights its y gyro double, calls it
"the vertical direction", and gives the reason as "a lot of unexpected turns" — turning is
rotation about the vertical axis, and its simulator (Webots) has y up. In our frame (z up,
x forward) that is the z gyro (yaw rate): ``GyroObjective`` weights (x, y, z) = (1, 1, 2).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hoap2_description.sensors import FOOT_SENSOR_NAMES, FOOT_SENSOR_POSITIONS
from planner.exceptions import SearchSpaceError, ShapeError

THESIS_GYRO_WEIGHTS = (1.0, 1.0, 2.0)
"""λ for our gyro (x, y, z): the thesis's doubled vertical axis is our z (yaw rate)."""
AXES_ALIKE_GYRO_WEIGHTS = (2.5, 7.0, 1.0)
"""λ (x, y, z) that make the three axes count alike where a walk starts: about 1 / the mean
square of each axis on the reference gait's unoptimised cycle at scale 0.8 without the filter
(0.635 / 0.382 / 0.968 rad/s on sim-gap:0). Under the thesis's λ the pitch is 2 % of that
cycle's Γ, and a search that halves Γ leaves the pitch as it was
(docs/experiments/2026-12-18-travel.md)."""

class Objective:
    """Base class: ``__call__(states (K, S)) -> (K,)`` costs."""

    def __call__(self, states: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        raise NotImplementedError

    def __add__(self, other: Objective) -> Objective:
        return SumObjective((self, other))

    def __rmul__(self, factor: float) -> Objective:
        return ScaledObjective(float(factor), self)

    @staticmethod
    def _columns(states: np.ndarray, columns: Sequence[int]) -> np.ndarray:
        states = np.atleast_2d(np.asarray(states, dtype=float))
        if states.ndim != 2 or max(columns) >= states.shape[1]:
            raise ShapeError(f"states have shape {states.shape}; the objective reads columns "
                             f"{tuple(columns)}")
        return states[:, list(columns)]


class SumObjective(Objective):
    """Σ of terms."""

    def __init__(self, terms: Sequence[Objective]) -> None:
        self.terms = tuple(t for term in terms for t in (
            term.terms if isinstance(term, SumObjective) else (term,)))

    def __call__(self, states: np.ndarray) -> np.ndarray:
        return sum(term(states) for term in self.terms)

    def describe(self) -> dict[str, Any]:
        return {"kind": "sum", "terms": [t.describe() for t in self.terms]}


class ScaledObjective(Objective):
    """factor × term."""

    def __init__(self, factor: float, term: Objective) -> None:
        self.factor, self.term = factor, term

    def __call__(self, states: np.ndarray) -> np.ndarray:
        return self.factor * self.term(states)

    def describe(self) -> dict[str, Any]:
        return {"kind": "scaled", "factor": self.factor, "term": self.term.describe()}


class QuadraticObjective(Objective):
    """Σ_i λ_i (s_{c_i} − target_i)² over state columns c (a weighted squared error)."""

    def __init__(self, columns: Sequence[int], weights: Sequence[float],
                 target: Sequence[float] | float = 0.0) -> None:
        self.columns = tuple(int(c) for c in columns)
        self.weights = np.asarray(weights, dtype=float)
        self.target = np.broadcast_to(np.asarray(target, dtype=float), self.weights.shape)
        if self.weights.shape != (len(self.columns),):
            raise ShapeError(f"{len(self.weights)} weights for {len(self.columns)} columns")

    def __call__(self, states: np.ndarray) -> np.ndarray:
        return ((self._columns(states, self.columns) - self.target) ** 2) @ self.weights

    def describe(self) -> dict[str, Any]:
        return {"kind": type(self).__name__, "columns": self.columns,
                "weights": self.weights.tolist(), "target": self.target.tolist()}


class GyroObjective(QuadraticObjective):
    """Thesis eq 4.6: Γ(ω) = λx ωx² + λy ωy² + λz ωz², ω rad/s in state columns 0–2.
    Default λ = ``THESIS_GYRO_WEIGHTS`` (yaw rate doubled)."""

    def __init__(self, weights: Sequence[float] = THESIS_GYRO_WEIGHTS,
                 columns: Sequence[int] = (0, 1, 2)) -> None:
        super().__init__(columns, weights)


class LinearObjective(Objective):
    """Σ_i w_i s_{c_i}: e.g. a negative weight on a forward-velocity column rewards progress."""

    def __init__(self, columns: Sequence[int], weights: Sequence[float]) -> None:
        self.columns = tuple(int(c) for c in columns)
        self.weights = np.asarray(weights, dtype=float)
        if self.weights.shape != (len(self.columns),):
            raise ShapeError(f"{len(self.weights)} weights for {len(self.columns)} columns")

    def __call__(self, states: np.ndarray) -> np.ndarray:
        return self._columns(states, self.columns) @ self.weights

    def describe(self) -> dict[str, Any]:
        return {"kind": "LinearObjective", "columns": self.columns,
                "weights": self.weights.tolist()}


class CenterOfPressureObjective(Objective):
    """Keep each foot's centre of pressure (a ZMP proxy) near the sole centre.

    columns: the 8 state columns of the foot force sensors, in ``FOOT_SENSOR_NAMES`` order, N.
    Cost per foot = ‖CoP − centre‖² (m²) × (F / (F + min_load))², F the foot's total force: an
    unloaded (swing) foot contributes nothing and the cost stays smooth through touch-down.
    """

    def __init__(self, columns: Sequence[int], weight: float = 1.0,
                 min_load: float = 5.0) -> None:
        self.columns = tuple(int(c) for c in columns)
        if len(self.columns) != len(FOOT_SENSOR_NAMES):
            raise ShapeError(f"{len(self.columns)} columns, expected {len(FOOT_SENSOR_NAMES)}")
        self.weight, self.min_load = float(weight), float(min_load)
        self.positions = FOOT_SENSOR_POSITIONS.reshape(2, 4, 2)  # (foot, sensor, xy) m

    def __call__(self, states: np.ndarray) -> np.ndarray:
        forces = np.maximum(self._columns(states, self.columns), 0.0).reshape(-1, 2, 4)
        totals = forces.sum(axis=2)                               # (K, 2) N
        moments = np.einsum("kfs,fsx->kfx", forces, self.positions)  # (K, 2, 2) N·m
        offsets = moments / np.maximum(totals + self.min_load, 1e-9)[..., None]  # CoP·F/(F+F0), m
        return self.weight * np.sum(offsets**2, axis=(1, 2))

    def describe(self) -> dict[str, Any]:
        return {"kind": "CenterOfPressureObjective", "columns": self.columns,
                "weight": self.weight, "min_load": self.min_load}


class HeadingChangeCost:
    """A whole-rollout cost on turning: weight × (a cycle's predicted heading change − the
    reference cycle's)², rad² × weight.

    The heading change per cycle (``heading_change``) is the mean yaw rate over the rollout's
    rows (the z gyro, rad/s) times the cycle's duration, rad. A steady turn of a degree or two
    per cycle hardly moves Γ (a mean yaw rate of 0.02 rad/s against a gyro RMS of 0.2) but adds
    up over a run's cycles. It is taken against a reference cycle's, predicted from the same
    state by the same model (the cycle search's: the unoptimised cycle at the nominal
    duration), because the model's absolute heading is off by what it shares for every cycle
    (the gyro's bias, its friction at the stance sole), while the difference between two
    cycles is what a plan changes. Not an ``Objective``: it is one number per rollout, not a
    sum over its rows.
    """

    def __init__(self, weight: float, column: int = 2) -> None:
        if not weight >= 0:
            raise SearchSpaceError(f"heading weight is {weight}, expected ≥ 0")
        self.weight, self.column = float(weight), int(column)

    def heading_change(self, states: np.ndarray, cycle_duration: float) -> float:
        """rad: the mean of (R·L, S) ``states``' column ``column`` (yaw rate, rad/s) times
        ``cycle_duration`` (s): the heading change per cycle of R predicted cycles of L rows."""
        states = np.atleast_2d(np.asarray(states, dtype=float))
        if states.ndim != 2 or self.column >= states.shape[1]:
            raise ShapeError(f"states have shape {states.shape}; the heading change reads "
                             f"column {self.column}")
        return float(np.mean(states[:, self.column])) * float(cycle_duration)

    def __call__(self, heading_changes: np.ndarray, reference: float) -> np.ndarray:
        """(K,) costs of (K,) heading changes per cycle, rad, against ``reference``, rad."""
        return self.weight * (np.asarray(heading_changes, dtype=float) - reference) ** 2

    def describe(self) -> dict[str, Any]:
        return {"kind": "HeadingChangeCost", "weight": self.weight, "column": self.column}
