"""``CyclePredictor``: what the whole-cycle search (``planner.cycle_search``) needs of a model —
the predicted sensor readings of whole candidate cycles, continued from a recorded episode —
and ``RolloutCyclePredictor``, its adapter for the thesis's step predictors (``Predictor``:
TD-RBF, NARX), a closed-loop rollout batched over the candidates.

Alignment (``Episode``): ``context.actions[t]`` was chosen after ``context.states[t]``, so the
history a cycle continues from is the last ``order`` states and the ``order − 1`` actions that
led to them; the context's last action (chosen after its last state) is what a candidate
cycle's first row replaces.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from planner.episode import Episode
from planner.exceptions import InvalidEpisodeError, ShapeError
from planner.predictor import Prediction, Predictor


@runtime_checkable
class CyclePredictor(Protocol):
    """A model that predicts whole cycles."""

    def predict_cycles(self, context: Episode, cycles: Sequence[np.ndarray]) -> list[np.ndarray]:
        """context: the episode recorded so far; the candidate cycles continue from its end.
        cycles: K candidates, each (L_k, n) embedding coordinates [φ rad, r, h…], one row per
        command period.
        Returns K arrays (L_k, S): the predicted state after each command, in the columns of
        context.states (gyro rad/s first, then foot forces N where the objective uses them)."""


@runtime_checkable
class RangeReportingCyclePredictor(CyclePredictor, Protocol):
    """A ``CyclePredictor`` that also says where its inputs leave its training data."""

    def rollout_cycles(self, context: Episode, cycles: Sequence[np.ndarray]) -> list[Prediction]:
        """As ``predict_cycles``, each with its (L_k,) out-of-range counts."""


@runtime_checkable
class MultiContextCyclePredictor(CyclePredictor, Protocol):
    """A ``CyclePredictor`` that predicts the same candidates from several contexts in one
    call, cheaper than one call per context (the physics predictor decodes each candidate
    once)."""

    def predict_cycles_from(self, contexts: Sequence[Episode], cycles: Sequence[np.ndarray]
                            ) -> list[list[np.ndarray]]:
        """For each of ``contexts``, ``predict_cycles(context, cycles)``."""


@runtime_checkable
class TravelReportingCyclePredictor(MultiContextCyclePredictor, Protocol):
    """A ``MultiContextCyclePredictor`` that also predicts how far the robot travels."""

    def predict_cycles_travelled(self, contexts: Sequence[Episode],
                                 cycles: Sequence[np.ndarray]
                                 ) -> list[tuple[list[np.ndarray], list[np.ndarray]]]:
        """For each of ``contexts``: ``predict_cycles(context, cycles)``, and K (L_k, 2) paths
        of the robot's trunk over the candidates, m after each command, forward and left of
        where it was at the context's end, in its heading then."""


ENTRY_FACTOR = 4.0
"""A plan whose first cycle, entered from rest, is predicted at more than this many times its
steady cost falls there in the model. On CMU 07_01 at 1.0 (sim-gap:0, 3, 4, 5: the commands
of 20 recorded runs replayed from the opening stance in the model identified on the three
runs before each), the 9 runs that fell 0.4–0.7 s into their first cycle are predicted at
first-cycle Γ 17–31, the 11 others at 0.7–4.8, where a standing run measures Γ 1–3
(docs/experiments/2026-12-18-cycle-entry.md)."""


@runtime_checkable
class EntryCyclePredictor(CyclePredictor, Protocol):
    """A ``CyclePredictor`` that also predicts how a run enters a candidate cycle from rest:
    every run begins standing at home and blends into the cycle's first posture, and a cycle
    that continues a recorded walk calmly may fall in the first step after that blend."""

    def predict_entries(self, context: Episode, cycles: Sequence[np.ndarray]
                        ) -> list[np.ndarray]:
        """K arrays (L_k, S): the predicted state after each command of each candidate's
        first cycle, entered from rest, in the columns of context.states."""


class RolloutCyclePredictor:
    """A fitted ``Predictor`` as a ``CyclePredictor``: each candidate is a closed-loop rollout
    (``Predictor.rollout``) from the context's history, all candidates advanced together one
    command at a time through ``Predictor.predict_batch``."""

    def __init__(self, predictor: Predictor) -> None:
        predictor.require_fitted()
        self.predictor = predictor

    def describe(self) -> dict:
        """The step predictor's description (``Predictor.describe``), for metadata."""
        return self.predictor.describe()

    def history(self, context: Episode) -> tuple[np.ndarray, np.ndarray]:
        """(order, S) last states and (order − 1, n) the actions that led to them, oldest
        first: the ``state_history`` and ``action_history`` of ``Predictor.rollout``."""
        order = self.predictor.order
        if len(context) < order:
            raise InvalidEpisodeError(f"the context has {len(context)} rows, expected at least "
                                      f"the predictor's order {order}")
        if context.state_names != self.predictor.state_names:
            raise InvalidEpisodeError(f"the context's states {context.state_names} are not the "
                                      f"predictor's {self.predictor.state_names}")
        last = len(context) - 1
        return context.states[last + 1 - order:], context.actions[last + 1 - order:last]

    def predict_cycles(self, context: Episode, cycles: Sequence[np.ndarray]) -> list[np.ndarray]:
        return [prediction.states for prediction in self.rollout_cycles(context, cycles)]

    def rollout_cycles(self, context: Episode, cycles: Sequence[np.ndarray]) -> list[Prediction]:
        predictor = self.predictor
        n = predictor.action_dim
        cycles = [np.asarray(c, dtype=float) for c in cycles]
        for k, cycle in enumerate(cycles):
            if cycle.ndim != 2 or cycle.shape[1] != n or len(cycle) == 0:
                raise ShapeError(f"cycle {k} has shape {cycle.shape}, expected (L, {n}) with "
                                 "L ≥ 1")
        if not cycles:
            return []
        state_history, action_history = self.history(context)
        count, longest = len(cycles), max(len(c) for c in cycles)
        lengths = np.array([len(c) for c in cycles])
        padded = np.zeros((count, longest, n))  # (K, L_max, n) candidates, zero past each end
        for k, cycle in enumerate(cycles):
            padded[k, :len(cycle)] = cycle
        states = np.repeat(state_history[None], count, axis=0)       # (K, order, S)
        actions = np.repeat(np.vstack([action_history, np.zeros((1, n))])[None], count,
                            axis=0)                                   # (K, order, n), a_t last
        predicted = np.zeros((count, longest, predictor.state_dim))  # (K, L_max, S)
        out_of_range = np.zeros((count, longest), dtype=int)
        for t in range(longest):
            active = np.flatnonzero(lengths > t)
            actions[active, -1] = padded[active, t]
            step = predictor.predict_batch(states[active], actions[active], warn=False,
                                           return_out_of_range=True)
            predicted[active, t] = step.states
            out_of_range[active, t] = step.out_of_range
            states[active] = np.concatenate([states[active, 1:], step.states[:, None]], axis=1)
            actions[active] = np.concatenate([actions[active, 1:], np.zeros((len(active), 1, n))],
                                             axis=1)
        return [Prediction(predicted[k, :lengths[k]], out_of_range[k, :lengths[k]])
                for k in range(count)]
