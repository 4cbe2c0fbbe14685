"""How far a cycle travels: what its commands say (``commanded_travel``), what a rollout of it
travels once past its first cycle (``steady_travel``), and the whole-cycle search's cost on a
plan the model predicts to travel less (``TravelCost``).

Γ alone is lowest for a robot that stands: a search that only calms the gyro shrinks the
cycle's steps until the walk shuffles on the spot (the reference gait at 0.8 without the
filter: gyro 2–5× lower, 0.07–0.14 m instead of 0.15 m; docs/experiments/2026-12-18-travel.md).
The travel cost keeps the motion's purpose, its travel, in the search's objective.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from eigenpose.stickfigure import full_pose
from hoap2_description.poses import SIDES, sole_poses_in_trunk
from planner.exceptions import SearchSpaceError, ShapeError

MIN_COMMANDED_TRAVEL = 0.005
"""m per cycle: a cycle whose commands travel less (a motion in place) has no travel cost."""


def commanded_travel(cycle: np.ndarray, joint_names: Sequence[str]) -> np.ndarray:
    """(2,) m per cycle, forward and left in the trunk's frame: how far the (L, k) joint
    targets (rad, joints ``joint_names``, the others at ``home_pose``), run as a cycle, move
    the trunk if the lower sole at each command is planted and does not slip. Each step
    between two commands on the same support sole moves the trunk by minus that sole's move
    in the trunk's frame; a change of support moves it by nothing."""
    cycle = np.asarray(cycle, dtype=float)
    if cycle.ndim != 2 or cycle.shape[1] != len(joint_names) or len(cycle) < 2:
        raise ShapeError(f"cycle has shape {cycle.shape}, expected (L ≥ 2, "
                         f"{len(joint_names)}) joint targets")
    soles = np.empty((len(cycle), len(SIDES), 3))
    for row, q in enumerate(full_pose(cycle, joint_names)):
        poses = sole_poses_in_trunk(q)
        soles[row] = [poses[side][1] for side in SIDES]
    soles = np.concatenate([soles, soles[:1]])  # the cycle closes on its first command
    support = np.argmin(soles[:, :, 2], axis=1)
    rows = np.flatnonzero(support[:-1] == support[1:])
    moves = soles[rows + 1, support[rows], :2] - soles[rows, support[rows], :2]
    return -moves.sum(axis=0)


def steady_travel(path: np.ndarray, cycle_length: int) -> np.ndarray:
    """(2,) m: what a rollout of whole cycles of ``cycle_length`` commands travels in its last
    cycle, from its (T, 2) trunk ``path`` (m after each command, from where the rollout began;
    T a multiple of the cycle). The first cycle after a switch carries the previous cycle's
    momentum: on ``sim-gap:3`` a plan predicted 0.043 m in its first cycle and 0.026–0.028 in
    the five after, and the robot walked 0.030 a cycle with it
    (docs/experiments/2026-12-18-stepping-and-spread.md); with one cycle, that one's."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or not 1 <= cycle_length <= len(path):
        raise ShapeError(f"trunk path has shape {path.shape}, expected (T ≥ {cycle_length}, 2) m")
    start = path[-1 - cycle_length] if len(path) > cycle_length else np.zeros(2)
    return path[-1] - start


class TravelCost:
    """A whole-rollout cost on travelling less than the cycle commands: weight × the reference
    cycle's predicted Γ × (1 − p / |c|)² where p < |c|, else 0; p is a candidate's predicted
    travel per cycle along ``commanded`` c (``commanded_travel`` of the source cycle, m per
    cycle, forward and left).

    The reference Γ (the cycle search's: the unoptimised cycle's, predicted from the same state)
    makes ``weight`` a share of what the search minimises: at weight 1 a plan that travels
    nowhere pays the unoptimised cycle's whole Γ. The shortfall is squared so that a plan a
    little short of the commands pays little, and none pays for travelling further. Not an
    ``Objective``: it is one number per rollout, as ``HeadingChangeCost`` is.
    """

    def __init__(self, weight: float, commanded: np.ndarray) -> None:
        commanded = np.asarray(commanded, dtype=float)
        if not weight >= 0:
            raise SearchSpaceError(f"travel weight is {weight}, expected ≥ 0")
        if commanded.shape != (2,) or not np.all(np.isfinite(commanded)):
            raise ShapeError(f"commanded travel has shape {commanded.shape}, expected finite "
                             "(2,) m per cycle")
        self.weight, self.commanded = float(weight), commanded

    def shortfall(self, travel: np.ndarray) -> np.ndarray:
        """(K,) 1 − p / |c| of (K, 2) travels per cycle, m: 0 where p ≥ |c|, above 1 for a
        candidate that travels backwards, and 0 for all where the commands travel less than
        ``MIN_COMMANDED_TRAVEL``."""
        travel = np.atleast_2d(np.asarray(travel, dtype=float))
        length = float(np.linalg.norm(self.commanded))
        if length < MIN_COMMANDED_TRAVEL:
            return np.zeros(len(travel))
        progress = travel @ (self.commanded / length)
        return np.clip(1.0 - progress / length, 0.0, None)

    def __call__(self, travel: np.ndarray, reference_cost: float) -> np.ndarray:
        """(K,) costs of (K, 2) predicted travels per cycle, m, against ``reference_cost``."""
        return self.weight * reference_cost * self.shortfall(travel) ** 2

    def describe(self) -> dict[str, Any]:
        return {"kind": "TravelCost", "weight": self.weight,
                "commanded_m_per_cycle": self.commanded.tolist()}
