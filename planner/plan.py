"""``Plan``: one planned motion cycle — the action sequence in embedding coordinates, the joint
targets it maps to, what the predictor expects of it, and how it was made."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hoap2_description.fileio import load_archive, require, save_archive
from hoap2_description.trajectory import JointTrajectory
from planner.exceptions import InvalidPlanError

KIND = "Plan"
_ARRAYS = ("coords", "phase", "q", "predicted_states", "predicted_cost", "out_of_range",
           "initial_states", "initial_actions")


@dataclass
class Plan:
    """coords: (T, n) actions [φ rad in [0, 2π), r, h1 … h_{n−2}], one per command period.
    phase: (T,) φ unwrapped, rad; strictly increasing within the plan.
    joint_names: names of the columns of ``q``.
    q: (T, m) joint targets, rad (``to_joints`` of ``coords``).
    command_period: s between two actions (one predictor time step).
    predicted_states: (T, S) the predictor's s_{t+1} for each action (closed-loop).
    predicted_cost: (T,) objective of each predicted state.
    out_of_range: (T,) count of the predictor's input features outside its training range.
    initial_states: (order, S) and initial_actions: (order − 1, n): the history planned from.
    metadata: mode, optimiser, ε's, objective, predictor, seed, scale, episode, timings,
        software versions, whether the cycle completed.
    """

    coords: np.ndarray
    phase: np.ndarray
    joint_names: tuple[str, ...]
    q: np.ndarray
    command_period: float
    predicted_states: np.ndarray
    predicted_cost: np.ndarray
    out_of_range: np.ndarray
    initial_states: np.ndarray
    initial_actions: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in _ARRAYS:
            setattr(self, name, np.asarray(getattr(self, name),
                                           dtype=int if name == "out_of_range" else float))
        self.joint_names = tuple(self.joint_names)
        n_steps = len(self.coords)
        expected = {"coords": 2, "phase": 1, "q": 2, "predicted_states": 2,
                    "predicted_cost": 1, "out_of_range": 1}
        for name, ndim in expected.items():
            value = getattr(self, name)
            if value.ndim != ndim or len(value) != n_steps:
                raise InvalidPlanError(f"{name} has shape {value.shape}, expected {ndim}-D with "
                                       f"{n_steps} rows (one per action)")
            if not np.all(np.isfinite(value)):
                raise InvalidPlanError(f"{name} is not finite")
        if self.q.shape[1] != len(self.joint_names):
            raise InvalidPlanError(f"q has {self.q.shape[1]} columns for "
                                   f"{len(self.joint_names)} joint names")
        if not (np.isfinite(self.command_period) and self.command_period > 0):
            raise InvalidPlanError(f"command_period is {self.command_period}, expected > 0 s")
        if np.any(np.diff(self.phase) <= 0):
            raise InvalidPlanError("phase does not strictly increase")

    @property
    def n_steps(self) -> int:
        return len(self.coords)

    @property
    def times(self) -> np.ndarray:
        """(T,) time of each command from the start of the plan, s."""
        return np.arange(self.n_steps) * self.command_period

    @property
    def duration(self) -> float:
        """Length of the cycle, s."""
        return self.n_steps * self.command_period

    def to_joint_trajectory(self) -> JointTrajectory:
        """The joint targets at 1 / command_period Hz, with the plan's metadata."""
        return JointTrajectory(self.joint_names, 1.0 / self.command_period, self.q,
                               metadata={"source": "planner.Plan", **self.metadata})

    def save(self, path: str | os.PathLike) -> Path:
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        arrays.update(joint_names=np.array(self.joint_names),
                      command_period=np.array(self.command_period))
        return save_archive(path, KIND, arrays, self.metadata)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Plan:
        arrays, metadata = load_archive(path, KIND)
        require(arrays, path, *_ARRAYS, "joint_names", "command_period")
        try:
            return cls(joint_names=tuple(str(n) for n in arrays["joint_names"]),
                       command_period=float(arrays["command_period"]), metadata=metadata,
                       **{name: arrays[name] for name in _ARRAYS})
        except InvalidPlanError as exc:
            raise InvalidPlanError(f"{path}: {exc}") from None
