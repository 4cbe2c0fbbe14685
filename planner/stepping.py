"""The whole-cycle search's cost on a plan the model predicts to lift a sole too little to step
(``SteppingCost``).

A walk steps only if each sole leaves the floor every cycle (``hoap2_description.walk``'s
stepping rule: two touch-downs a cycle). Calming the gyro favours cycles that keep both soles
loaded, and a sole that is lifted for a few commands a cycle is one the robot sets down early
on some cycles: on ``sim-gap:4`` the reference gait's learned cycle lifted its right sole for
6–13 of its 121 commands, and the robot missed two of its sixteen touch-downs, too few to
step by the rule. The model predicts those lifts command for command (8 of 24 cycles to the
command on that robot, the others within 10), so the search can keep them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hoap2_description.walk import STEPPING_LIFTED_SHARE, soles_loaded
from planner.exceptions import SearchSpaceError, ShapeError


class SteppingCost:
    """A whole-rollout cost on a sole lifted less than ``lift_share`` of a cycle: weight × the
    reference cycle's predicted Γ × the mean over the rollout's cycles of Σ over the two soles
    of (1 − s / lift_share)² where s < lift_share, s being the share of the cycle's commands
    after which the sole carries no weight (``hoap2_description.walk.soles_loaded``).

    ``lift_share`` is the stepping rule's share of lifted time (``STEPPING_LIFTED_SHARE``) asked
    of each sole, not of the two together, so that neither sole's step is the one the robot
    skips. The reference Γ makes ``weight`` a share of what the search minimises, as
    ``planner.travel.TravelCost``'s does: at weight 1, a cycle in which neither sole leaves the
    floor pays twice the unoptimised cycle's Γ. Not an ``Objective``: it is one number per
    rollout.
    """

    def __init__(self, weight: float, lift_share: float = STEPPING_LIFTED_SHARE) -> None:
        if not weight >= 0:
            raise SearchSpaceError(f"stepping weight is {weight}, expected ≥ 0")
        if not 0 < lift_share < 1:
            raise SearchSpaceError(f"lift share is {lift_share}, expected in (0, 1)")
        self.weight, self.lift_share = float(weight), float(lift_share)

    def lifted_shares(self, sole_forces: np.ndarray, cycle_length: int) -> np.ndarray:
        """(C, 2) the share of each of the C whole cycles of ``cycle_length`` commands in
        (T, 2) ``sole_forces`` (N, the left and the right sole's totals; T ≥ cycle_length)
        during which each sole carries no weight."""
        sole_forces = np.asarray(sole_forces, dtype=float)
        if sole_forces.ndim != 2 or sole_forces.shape[1] != 2:
            raise ShapeError(f"sole forces have shape {sole_forces.shape}, expected (T, 2) N")
        cycles = len(sole_forces) // cycle_length if cycle_length >= 1 else 0
        if cycles < 1:
            raise ShapeError(f"{len(sole_forces)} rows of sole forces hold no whole cycle of "
                             f"{cycle_length} commands")
        lifted = ~soles_loaded(sole_forces[:cycles * cycle_length])
        return lifted.reshape(cycles, cycle_length, 2).mean(axis=1)

    def shortfall(self, sole_forces: np.ndarray, cycle_length: int) -> float:
        """The mean over the cycles of Σ over the soles of max(0, 1 − share / lift_share)²:
        0 for a rollout in which both soles are lifted long enough every cycle, 2 for one in
        which neither leaves the floor (NaN forces: NaN, a diverged rollout)."""
        if not np.all(np.isfinite(sole_forces)):
            return float("nan")
        shares = self.lifted_shares(sole_forces, cycle_length)
        short = np.clip(1.0 - shares / self.lift_share, 0.0, None)
        return float(np.mean(np.sum(short**2, axis=1)))

    def __call__(self, shortfalls: np.ndarray, reference_cost: float) -> np.ndarray:
        """(K,) costs of (K,) ``shortfall``s against ``reference_cost``."""
        return self.weight * reference_cost * np.asarray(shortfalls, dtype=float)

    def describe(self) -> dict[str, Any]:
        return {"kind": "SteppingCost", "weight": self.weight, "lift_share": self.lift_share}
