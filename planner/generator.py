"""``MotionGenerator``: model-predictive planning of one motion cycle (thesis §4.2–4.4, §6.3).

Step by step (eq 4.7): from the history of (predicted) states and chosen actions, pick the action
in the search box (eq 4.9–4.13) whose predicted next state minimises the objective, append it and
its predicted state to the history, and repeat until the phase has advanced by one cycle (2π).
The step whose phase would reach φ_start + 2π is the next cycle's first and is not included.

Modes:
- "phase": motion-phase optimisation (eq 4.14; ε_r = ε_h = 0): the action is [φ, g(φ)]. It
  works unchanged for n-D (hyperdimensional) embeddings (§6.3, eq 6.10–6.11).
- "full": φ and every other coordinate: [φ, g(φ) + δ], |δ_i| ≤ ε_i — the thesis's 3-D
  optimisation (§4.4) when n = 3.
"""

from __future__ import annotations

import time
import warnings
from typing import Any, Protocol, runtime_checkable

import numpy as np

from hoap2_description.fileio import software_versions
from planner.exceptions import (
    IncompleteCycleWarning,
    OutOfRangeWarning,
    PredictionDivergedError,
    SearchSpaceError,
    ShapeError,
)
from planner.objective import GyroObjective, Objective
from planner.plan import Plan
from planner.predictor import Predictor
from planner.search import Cost, CrossEntropy, Optimiser, SearchBox, ZoomSearch

MODES = ("phase", "full")


@runtime_checkable
class ActionEmbedding(Protocol):
    """What the generator needs of ``eigenpose.ActionSubspace`` (coords = [φ, r, h1 … h_{n−2}],
    φ in [0, 2π)). ``joint_names`` (m names) and ``scale`` are read when present."""

    def g(self, phi: np.ndarray) -> np.ndarray:
        """(N,) φ rad → (N, n−1) [r, h…] on the learned curve (eq 3.23 / 6.10)."""

    def to_joints(self, coords: np.ndarray) -> np.ndarray:
        """(N, n) coordinates → (N, m) joint angles, rad."""


def default_optimiser(mode: str) -> Optimiser:
    """The fast optimiser for a mode: batched zoom in 1-D, cross-entropy otherwise."""
    return ZoomSearch() if mode == "phase" else CrossEntropy()


class MotionGenerator:
    """predictor: a fitted ``Predictor`` whose actions are the embedding's n coordinates.
    embedding: an ``ActionEmbedding``.
    epsilon_phase: ε_φ, rad, 0 < ε_φ < 2π (choose above the largest per-step phase change of
        the motion being improved, §5.2).
    mode: "phase" or "full".  epsilon_offsets: ε of r, h1, … (scalar or (n−1,)) in "full" mode
        (thesis: 0.5).  objective: default ``GyroObjective()``.  optimiser: default
        ``default_optimiser(mode)``; ``BruteForce()`` is the thesis's search.
    joint_names: names of ``to_joints``' columns (default: ``embedding.joint_names``).
    seed: seeds the optimiser's sampling.
    min_phase_step: rad, 0 ≤ it < ε_φ: the phase advances at least this much per step
        (φ_{t−1} + min < φ_s ≤ φ_{t−1} + ε_φ). The thesis has 0; Γ of the gyro alone is least
        when the motion stops, so a learning loop needs a floor to keep the cycle going.
    out_of_range_cost: added to a candidate's cost per predictor input feature outside the
        training range (``Prediction.out_of_range``), in the objective's units; 0 (the thesis)
        searches the whole box. A soft trust region: a model fitted on few episodes
        extrapolates outside its data, and the optimiser seeks out exactly its errors there.
        ``Plan.predicted_cost`` stays the objective alone.
    max_phase_change: rad, > 0, or None (the thesis: no bound): each step's phase advance
        differs from the previous step's by at most this much, so the motion's speed changes
        smoothly. A greedy plan on a learned model otherwise alternates between the slowest
        and the fastest step the box allows, a jerk at every switch.
    """

    def __init__(self, predictor: Predictor, embedding: ActionEmbedding, *,
                 epsilon_phase: float, mode: str = "phase",
                 epsilon_offsets: float | np.ndarray = 0.5, objective: Objective | None = None,
                 optimiser: Optimiser | None = None,
                 joint_names: tuple[str, ...] | None = None, seed: int = 0,
                 min_phase_step: float = 0.0, out_of_range_cost: float = 0.0,
                 max_phase_change: float | None = None) -> None:
        if mode not in MODES:
            raise SearchSpaceError(f"mode is {mode!r}, expected one of {MODES}")
        predictor.require_fitted()
        self.predictor, self.embedding, self.mode = predictor, embedding, mode
        self.n_coords = 1 + np.asarray(embedding.g(np.zeros(1))).reshape(1, -1).shape[1]
        if predictor.action_dim != self.n_coords:
            raise ShapeError(f"the predictor was fitted on {predictor.action_dim}-column "
                             f"actions, the embedding has {self.n_coords} coordinates")
        offsets = np.broadcast_to(np.asarray(epsilon_offsets, dtype=float),
                                  (self.n_coords - 1,))
        self.epsilon_offsets = tuple(offsets.tolist()) if mode == "full" else ()
        SearchBox(0.0, epsilon_phase, self.epsilon_offsets)  # validates ε
        self.epsilon_phase = float(epsilon_phase)
        if not 0 <= min_phase_step < self.epsilon_phase:
            raise SearchSpaceError(f"min_phase_step is {min_phase_step}, expected 0 ≤ it < ε_φ "
                                   f"= {self.epsilon_phase}")
        self.min_phase_step = float(min_phase_step)
        if not out_of_range_cost >= 0:
            raise SearchSpaceError(f"out_of_range_cost is {out_of_range_cost}, expected ≥ 0")
        self.out_of_range_cost = float(out_of_range_cost)
        if max_phase_change is not None and not max_phase_change > 0:
            raise SearchSpaceError(f"max_phase_change is {max_phase_change}, expected > 0 or "
                                   "None")
        self.max_phase_change = None if max_phase_change is None else float(max_phase_change)
        self.objective = objective or GyroObjective()
        self.optimiser = optimiser or default_optimiser(mode)
        names = joint_names if joint_names is not None else getattr(embedding, "joint_names",
                                                                    None)
        if names is None:
            raise ShapeError("joint_names not given and the embedding has no joint_names")
        self.joint_names = tuple(names)
        self.seed = int(seed)

    def coords(self, candidates: np.ndarray) -> np.ndarray:
        """(K, d) search candidates [φ unwrapped, δ…] → (K, n) coordinates, φ in [0, 2π)."""
        phi = np.mod(candidates[:, 0], 2 * np.pi)
        on_curve = np.asarray(self.embedding.g(phi), dtype=float).reshape(len(phi), -1)
        if candidates.shape[1] > 1:
            on_curve = on_curve + candidates[:, 1:]
        return np.hstack([phi[:, None], on_curve])

    def box(self, previous_phase: float, previous_step: float | None = None) -> SearchBox:
        """The search box of the step after ``previous_phase`` (unwrapped φ_{t−1}, rad);
        ``previous_step`` (rad, φ_{t−1} − φ_{t−2}) narrows it by ``max_phase_change``."""
        low, high = self.min_phase_step, self.epsilon_phase
        if self.max_phase_change is not None and previous_step is not None:
            # Clamped into the box first, so a step outside it still leaves a valid range.
            step = min(max(previous_step, low), high)
            low = max(low, step - self.max_phase_change)
            high = min(high, step + self.max_phase_change)
        return SearchBox(previous_phase + low, high - low, self.epsilon_offsets)

    def step_cost(self, state_history: np.ndarray, action_history: np.ndarray) -> Cost:
        """The cost the optimiser minimises in one step: candidates (K, d) → Γ of the predicted
        next states (K,). Histories as in ``Predictor.predict``."""

        predict = self.predictor.given(state_history, action_history)

        def cost(candidates: np.ndarray) -> np.ndarray:
            prediction = predict(self.coords(candidates))
            total = (self.objective(prediction.states)
                     + self.out_of_range_cost * prediction.out_of_range)
            # A diverged (inf or NaN) prediction ranks last: NaN would otherwise win argmin.
            return np.where(np.isfinite(total), total, np.inf)

        return cost

    def plan_cycle(self, state_history: np.ndarray, action_history: np.ndarray,
                   command_period: float, *, start_phase: float | None = None,
                   max_steps: int = 2000, episode: int | None = None,
                   previous_step: float | None = None) -> Plan:
        """Plan one cycle from a history.

        state_history: (order, S) latest readings, oldest first (e.g. the end of the last run).
        action_history: (order − 1, n) the commands before them, oldest first.
        command_period: s per action.  start_phase: φ the cycle starts after, rad (default: the
        last action's φ; 0 when there is none).  max_steps: stop (and warn) after this many.
        episode: learning-loop episode number, recorded in the metadata.
        previous_step: rad, the phase step of the last executed action, which bounds the first
        step's with ``max_phase_change`` (None: the first step is not bounded by it).
        """
        order, predictor = self.predictor.order, self.predictor
        states = list(np.asarray(state_history, dtype=float).reshape(order, -1))
        past = list(np.asarray(action_history, dtype=float).reshape(order - 1, self.n_coords))
        initial_states, initial_actions = np.array(states), np.array(past).reshape(
            order - 1, self.n_coords)
        if start_phase is None:
            start_phase = float(past[-1][0]) if past else 0.0
        end_phase = start_phase + 2 * np.pi
        rng = np.random.default_rng(self.seed)
        phases, chosen, predicted, costs, flags = [], [], [], [], []
        evaluations, started = 0, time.perf_counter()
        phase, step_size = start_phase, previous_step
        while len(chosen) < max_steps:
            history = (np.array(states[-order:]),
                       np.array(past[len(past) - order + 1:]).reshape(order - 1, self.n_coords))
            cost = self.step_cost(*history)
            result = self.optimiser.minimise(cost, self.box(phase, step_size), rng)
            evaluations += result.evaluations
            if not np.isfinite(result.cost):
                raise PredictionDivergedError(
                    f"the predictor's rollout diverged at step {len(chosen)} of the plan "
                    f"(φ = {phase:.3f} rad): no candidate has a finite predicted cost")
            if result.candidate[0] >= end_phase:
                break
            action = self.coords(result.candidate[None, :])
            step = predictor.predict(*history, action, warn=False, return_out_of_range=True)
            step_size = float(result.candidate[0]) - phase
            phase = float(result.candidate[0])
            phases.append(phase)
            chosen.append(action[0])
            predicted.append(step.states[0])
            costs.append(float(self.objective(step.states)[0]))
            flags.append(int(step.out_of_range[0]))
            states.append(step.states[0])
            past.append(action[0])
        elapsed = time.perf_counter() - started
        completed = len(chosen) < max_steps
        if not completed:
            warnings.warn(IncompleteCycleWarning(
                f"stopped after {max_steps} steps at φ = {phase:.3f} rad, short of "
                f"{end_phase:.3f}: raise max_steps or ε_φ"), stacklevel=2)
        if any(flags):
            warnings.warn(OutOfRangeWarning(
                f"{np.count_nonzero(flags)} of {len(flags)} planned actions have predictor "
                "inputs outside the training range; their predictions are extrapolations"),
                stacklevel=2)
        coords = np.array(chosen).reshape(-1, self.n_coords)
        return Plan(
            coords=coords, phase=np.array(phases), joint_names=self.joint_names,
            q=np.asarray(self.embedding.to_joints(coords), dtype=float).reshape(
                len(coords), len(self.joint_names)),
            command_period=command_period,
            predicted_states=np.array(predicted).reshape(len(coords), -1),
            predicted_cost=np.array(costs), out_of_range=np.array(flags, dtype=int),
            initial_states=initial_states, initial_actions=initial_actions,
            metadata={**self._metadata(start_phase, completed, elapsed, evaluations,
                                       len(coords), episode), "previous_step": previous_step})

    def resolve(self, plan: Plan, optimiser: Optimiser) -> np.ndarray:
        """(T,) the best cost ``optimiser`` finds in each step of ``plan``, from the same history
        and box as the plan's: compares optimisers on identical sub-problems."""
        order = self.predictor.order
        states = np.vstack([plan.initial_states, plan.predicted_states])
        actions = np.vstack([plan.initial_actions, plan.coords])
        phases = np.concatenate([[plan.metadata["start_phase"]], plan.phase])
        steps = [plan.metadata.get("previous_step"), *np.diff(phases)]
        rng = np.random.default_rng(self.seed)
        costs = np.empty(plan.n_steps)
        for k in range(plan.n_steps):
            cost = self.step_cost(states[k:k + order], actions[k:k + order - 1])
            costs[k] = optimiser.minimise(cost, self.box(phases[k], steps[k]), rng).cost
        return costs

    def _metadata(self, start_phase: float, completed: bool, elapsed: float, evaluations: int,
                  n_steps: int, episode: int | None) -> dict[str, Any]:
        return {
            "mode": self.mode, "search_dims": 1 + len(self.epsilon_offsets),
            "optimiser": self.optimiser.describe(), "epsilon_phase": self.epsilon_phase,
            "min_phase_step": self.min_phase_step, "max_phase_change": self.max_phase_change,
            "out_of_range_cost": self.out_of_range_cost,
            "epsilon_offsets": list(self.epsilon_offsets), "objective": self.objective.describe(),
            "predictor": self.predictor.describe(), "seed": self.seed,
            "scale": getattr(self.embedding, "scale", None), "episode": episode,
            "start_phase": start_phase, "completed": completed,
            "timings": {"planning_s": elapsed, "per_step_s": elapsed / max(n_steps, 1),
                        "candidates_evaluated": evaluations},
            "software_versions": software_versions(),
        }
