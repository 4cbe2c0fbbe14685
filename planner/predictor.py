"""``Predictor``: the learned sensory-motor model s_{t+1} = F(s_t … s_{t−n+1}, a_t … a_{t−n+1})
(thesis eq 4.1), the small base class every predictor derives from.

What the base class owns, so that each model only supplies its regression:
- the input vector α (thesis eq 4.3) of an n-th order model, in this layout::

      α = [s_t, s_{t−1}, …, s_{t−n+1},                       past states
           e(a_{t−1}), …, e(a_{t−n+1}),  d(a_{t−1}, a_{t−2}), …   past actions and steps
           e(a_t), d(a_t, a_{t−1})]                          the candidate and its step

  The candidate comes last so that the part shared by every candidate of one planning step is
  one contiguous block (models may evaluate it once per step).
- the action encoding e(a): the phase φ (column ``phase_column`` of the coordinates) becomes
  (cos φ, sin φ), so consecutive cycles look alike and the jump 2π → 0 is no discontinuity;
  the other coordinates pass through unchanged. The step d(a', a) = a' − a, with φ's step
  wrapped to (−π, π], is the same information as e(a') given e(a), but scaled on its own it
  makes the speed of the motion (dφ/dt, §3.3) a full-range input: per-step phase changes are a
  few hundredths of a radian, invisible to Gaussian kernels as a difference of two encodings.
- with ``radius_column`` (r of the cylindrical coordinates, eq 3.22) the pair (φ, r) becomes
  the point (r cos φ, r sin φ) of the loop's rotation plane instead, and its step the
  difference of two such points: the posture's own position and velocity in the eigenpose
  frame. In polar form a smaller loop run at the same dφ is a different input from a slower
  one, though both move the joints more slowly; as points, both are the same feature — a
  shorter step — so what the model learns from one (re-timing) carries over to the other
  (shrinking); docs/experiments/2026-12-13-predictors.md.
- input scaling (zero mean, unit variance over the training rows) and the target: the increment
  s_{t+1} − s_t, scaled per state column. Predicting the increment makes "next = current" the
  zero model, which regularisation shrinks towards.
- range monitoring: an input feature outside [min, max] of the training rows widened by
  ``range_margin`` × (max − min) counts as out of range; predictions report the count per
  candidate and warn with ``OutOfRangeWarning``.
- saving and loading through ``hoap2_description.fileio`` (kind "Predictor"; the model's class
  is in the metadata).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import numpy as np

from hoap2_description.angles import wrap_angle
from hoap2_description.exceptions import FileFormatError
from hoap2_description.fileio import load_archive, require, save_archive, software_versions
from planner.episode import Episode, as_episodes
from planner.exceptions import (
    InvalidEpisodeError,
    NotFittedError,
    OutOfRangeWarning,
    ShapeError,
)

KIND = "Predictor"
_SCALING_FIELDS = ("input_mean", "input_std", "input_low", "input_high", "target_std")


class Prediction(NamedTuple):
    """states: (K, S) predicted next states.  out_of_range: (K,) number of input features outside
    the training range (0 = inside)."""

    states: np.ndarray
    out_of_range: np.ndarray


class Predictor:
    """Base class. Subclasses set ``kind`` and implement ``_fit_scaled``, ``_predict_scaled``,
    ``_parameters`` (hyper-parameters) and ``_weights`` / ``_set_weights`` (fitted arrays);
    ``_conditioned`` may precompute a history's share of a planning step.

    order: n of eq 4.1 (number of past states, and of actions including the candidate).
    phase_column: index of φ in the action coordinates, or None when no column is an angle.
    radius_column: index of r, encoded with φ as a point of the rotation plane (above), or
        None for the polar encoding (the thesis's inputs). Requires ``phase_column``.
    action_columns: which coordinate columns the model sees (None = all); e.g. (0,) for the
        φ-only NARX of thesis eq 6.11.
    range_margin: widening of the training range, as a fraction of each feature's span.
    seed: seeds every random choice of the fit.
    """

    kind: ClassVar[str] = ""
    registry: ClassVar[dict[str, type[Predictor]]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.kind:
            Predictor.registry[cls.kind] = cls

    def __init__(self, order: int = 2, phase_column: int | None = 0,
                 action_columns: Sequence[int] | None = None, range_margin: float = 0.1,
                 seed: int = 0, radius_column: int | None = None) -> None:
        if order < 1:
            raise ShapeError(f"order is {order}, expected ≥ 1")
        if radius_column is not None and (phase_column is None or radius_column == phase_column):
            raise ShapeError(f"radius_column {radius_column} needs a distinct phase_column "
                             f"(got {phase_column})")
        self.order = int(order)
        self.phase_column = None if phase_column is None else int(phase_column)
        self.radius_column = None if radius_column is None else int(radius_column)
        self.action_columns = None if action_columns is None else tuple(int(c) for c in
                                                                       action_columns)
        self.range_margin = float(range_margin)
        self.seed = int(seed)
        self.state_names: tuple[str, ...] = ()
        self.action_dim = 0
        self.scaling: dict[str, np.ndarray] = {}
        self.fit_info: dict[str, Any] = {}

    # ---------------------------------------------------------------- public API
    @property
    def state_dim(self) -> int:
        return len(self.state_names)

    @property
    def is_fitted(self) -> bool:
        return bool(self.scaling)

    def fit(self, episodes: Sequence[Episode | tuple[np.ndarray, np.ndarray]]) -> Predictor:
        """Learn from a list of episodes (``Episode`` or (states (T, S), actions (T, A)) pairs)."""
        episodes = as_episodes(episodes)
        self.state_names = episodes[0].state_names
        self.action_dim = episodes[0].actions.shape[1]
        self._check_action_columns()
        inputs, current, following, groups = self._rows(episodes)
        mean, std = inputs.mean(axis=0), inputs.std(axis=0)
        std[std < 1e-12] = 1.0  # a constant feature (e.g. an unused height) carries no scale
        increments = following - current
        target_std = increments.std(axis=0)
        target_std[target_std < 1e-12] = 1.0
        self.scaling = {"input_mean": mean, "input_std": std, "input_low": inputs.min(axis=0),
                        "input_high": inputs.max(axis=0), "target_std": target_std}
        self.fit_info = {"n_rows": len(inputs), "n_episodes": len(episodes)}
        self._fit_scaled((inputs - mean) / std, increments / target_std, groups)
        return self

    def predict(self, state_history: np.ndarray, action_history: np.ndarray,
                candidate_actions: np.ndarray, *, warn: bool = True,
                return_out_of_range: bool = False) -> np.ndarray | Prediction:
        """Next state for each of K candidate actions from one history.

        state_history: (order, S), oldest first (last row = s_t).
        action_history: (order−1, A) past actions, oldest first (last row = a_{t−1}).
        candidate_actions: (K, A) candidates for a_t.
        Returns (K, S), or a ``Prediction`` with the out-of-range counts.
        """
        result = self.given(state_history, action_history)(candidate_actions)
        if warn:
            self._warn(result.out_of_range)
        return result if return_out_of_range else result.states

    def given(self, state_history: np.ndarray,
              action_history: np.ndarray) -> Callable[[np.ndarray], Prediction]:
        """Fix one history (shapes as in ``predict``) and return candidates (K, A) →
        ``Prediction``: the history's share of the work is done once, for every later call
        (the optimiser calls it several times a planning step). Does not warn."""
        self.require_fitted()
        states = self._as_2d(state_history, (self.order, self.state_dim), "state_history")
        past = self._as_2d(action_history, (self.order - 1, self.action_dim), "action_history")
        shared = self._shared_inputs(states[None], past[None])[0]
        shared_outside = int(self._out_of_range(shared[None, :], 0).sum())
        d_shared = len(shared)
        mean, std = self.scaling["input_mean"], self.scaling["input_std"]
        model = self._conditioned((shared - mean[:d_shared]) / std[:d_shared])
        last = past[-1:] if len(past) else None

        def predict_candidates(candidate_actions: np.ndarray) -> Prediction:
            candidates = self._as_2d(candidate_actions, (None, self.action_dim),
                                     "candidate_actions")
            new = self._candidate_inputs(candidates, last)
            counts = shared_outside + self._out_of_range(new, d_shared)
            increments = model((new - mean[d_shared:]) / std[d_shared:])
            return self._finish(states[-1][None, :], increments, counts, False, True)

        return predict_candidates

    def predict_batch(self, state_histories: np.ndarray, action_histories: np.ndarray, *,
                      warn: bool = True,
                      return_out_of_range: bool = False) -> np.ndarray | Prediction:
        """General form: K independent histories.

        state_histories: (K, order, S) oldest first.  action_histories: (K, order, A) oldest
        first, the last row being a_t.  Returns (K, S) (or a ``Prediction``).
        """
        self.require_fitted()
        states = np.asarray(state_histories, dtype=float)
        actions = np.asarray(action_histories, dtype=float)
        if states.ndim != 3 or states.shape[1:] != (self.order, self.state_dim):
            raise ShapeError(f"state_histories has shape {states.shape}, expected "
                             f"(K, {self.order}, {self.state_dim})")
        if actions.shape != (len(states), self.order, self.action_dim):
            raise ShapeError(f"action_histories has shape {actions.shape}, expected "
                             f"({len(states)}, {self.order}, {self.action_dim})")
        inputs = self._assemble(states, actions)
        counts = self._out_of_range(inputs, 0)
        scaled = (inputs - self.scaling["input_mean"]) / self.scaling["input_std"]
        increments = self._predict_scaled(scaled)
        return self._finish(states[:, -1], increments, counts, warn, return_out_of_range)

    def rollout(self, state_history: np.ndarray, action_history: np.ndarray,
                actions: np.ndarray, *, warn: bool = True) -> Prediction:
        """Closed-loop (parallel) run: feed each prediction back as the next state.

        state_history: (order, S), action_history: (order−1, A) as in ``predict``;
        actions: (T, A) applied in turn. Returns ``Prediction`` with states (T, S) = predicted
        s_{t+1} … s_{t+T} and out_of_range (T,).
        """
        states = list(self._as_2d(state_history, (self.order, self.state_dim), "state_history"))
        past = list(self._as_2d(action_history, (self.order - 1, self.action_dim),
                                "action_history"))
        actions = self._as_2d(actions, (None, self.action_dim), "actions")
        out, counts = [], []
        for action in actions:
            step = self.predict(np.array(states[-self.order:]),
                                np.array(past[len(past) - self.order + 1:]).reshape(
                                    self.order - 1, self.action_dim),
                                action[None, :], warn=False, return_out_of_range=True)
            states.append(step.states[0])
            past.append(action)
            out.append(step.states[0])
            counts.append(step.out_of_range[0])
        result = Prediction(np.array(out).reshape(len(actions), self.state_dim),
                            np.array(counts, dtype=int))
        if warn:
            self._warn(result.out_of_range)
        return result

    def one_step(self, episode: Episode) -> Prediction:
        """Series-parallel predictions of ``episode.states[order:]`` from the recorded history:
        states (T − order, S)."""
        self.require_fitted()
        inputs, current, _, _ = self._rows([episode])
        scaled = (inputs - self.scaling["input_mean"]) / self.scaling["input_std"]
        return self._finish(current, self._predict_scaled(scaled),
                            self._out_of_range(inputs, 0), False, True)

    def describe(self) -> dict[str, Any]:
        """Kind, hyper-parameters and fit summary, for metadata."""
        return {"kind": self.kind, "order": self.order, "phase_column": self.phase_column,
                "radius_column": self.radius_column, "action_columns": self.action_columns,
                "range_margin": self.range_margin, "seed": self.seed,
                "parameters": self._parameters(), "fit": dict(self.fit_info)}

    def save(self, path: str | os.PathLike) -> Path:
        self.require_fitted()
        arrays = {**self.scaling, **self._weights(), "state_names": np.array(self.state_names)}
        metadata = {**self.describe(), "action_dim": self.action_dim,
                    "software_versions": software_versions()}
        return save_archive(path, KIND, arrays, metadata)

    @staticmethod
    def load(path: str | os.PathLike) -> Predictor:
        """Load any predictor saved with ``save``; its class comes from the archive."""
        arrays, metadata = load_archive(path, KIND)
        kind = metadata.get("kind")
        if kind not in Predictor.registry:
            raise FileFormatError(f"{path}: field 'kind' is {kind!r}, expected one of "
                                  f"{sorted(Predictor.registry)}")
        cls = Predictor.registry[kind]
        require(arrays, path, "state_names", *_SCALING_FIELDS, *cls.weight_fields)
        base = {k: metadata[k] for k in ("order", "phase_column", "action_columns",
                                         "range_margin", "seed")}
        base["radius_column"] = metadata.get("radius_column")  # absent before it existed
        model = cls(**base, **metadata.get("parameters", {}))
        model.state_names = tuple(str(n) for n in arrays["state_names"])
        model.action_dim = int(metadata["action_dim"])
        model.scaling = {k: arrays[k] for k in _SCALING_FIELDS}
        model.fit_info = dict(metadata.get("fit", {}))
        model._set_weights({k: arrays[k] for k in cls.weight_fields})
        return model

    # ---------------------------------------------------------------- subclass hooks
    weight_fields: ClassVar[tuple[str, ...]] = ()

    def _fit_scaled(self, inputs: np.ndarray, targets: np.ndarray, groups: np.ndarray) -> None:
        """inputs (N, D) scaled α; targets (N, S) scaled increments; groups (N,) episode index."""
        raise NotImplementedError

    def _predict_scaled(self, inputs: np.ndarray) -> np.ndarray:
        """(K, D) scaled α → (K, S) scaled increments."""
        raise NotImplementedError

    def _conditioned(self, shared: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """shared (D0,) scaled history inputs → function of the scaled candidate inputs
        (K, D − D0) → (K, S) scaled increments. Override to precompute the history's part."""
        return lambda new: self._predict_scaled(
            np.hstack([np.broadcast_to(shared, (len(new), len(shared))), new]))

    def _parameters(self) -> dict[str, Any]:
        return {}

    def _weights(self) -> dict[str, np.ndarray]:
        return {}

    def _set_weights(self, weights: dict[str, np.ndarray]) -> None:
        del weights

    # ---------------------------------------------------------------- internals
    def _used_columns(self) -> tuple[int, ...]:
        return self.action_columns if self.action_columns is not None else tuple(
            range(self.action_dim))

    def _check_action_columns(self) -> None:
        columns = self._used_columns()
        phase = () if self.phase_column is None else (self.phase_column,)
        bad = [c for c in (*columns, *phase) if not 0 <= c < self.action_dim]
        if bad or (self.radius_column in columns and self.phase_column not in columns):
            raise InvalidEpisodeError(
                f"action columns {columns} / phase column {self.phase_column} / radius column "
                f"{self.radius_column} do not fit actions with {self.action_dim} columns (r is "
                f"encoded with φ, so a model that sees r sees φ)")

    def _as_point(self) -> bool:
        """(φ, r) encoded as a point: both are seen (a φ-only model keeps (cos φ, sin φ))."""
        return self.radius_column is not None and self.radius_column in self._used_columns()

    def _encode(self, actions: np.ndarray) -> np.ndarray:
        """(..., A) coordinates → (..., E) used columns, φ → (cos φ, sin φ), or (φ, r) →
        (r cos φ, r sin φ) with a radius column."""
        as_point = self._as_point()
        parts = []
        for c in self._used_columns():
            if c == self.phase_column:
                radius = actions[..., self.radius_column] if as_point else 1.0
                parts += [radius * np.cos(actions[..., c]), radius * np.sin(actions[..., c])]
            elif not (as_point and c == self.radius_column):
                parts.append(actions[..., c])
        return np.stack(parts, axis=-1)

    def _difference(self, newer: np.ndarray, older: np.ndarray) -> np.ndarray:
        """(..., A) pairs of coordinates → (..., len(used columns)) steps, φ's wrapped; with a
        radius column, (φ, r)'s step is the difference of their points."""
        if self._as_point():
            return self._encode(newer) - self._encode(older)
        columns = self._used_columns()
        step = newer[..., columns] - older[..., columns]
        if self.phase_column in columns:
            i = columns.index(self.phase_column)
            step[..., i] = wrap_angle(step[..., i])
        return step

    def _shared_inputs(self, states: np.ndarray, past: np.ndarray) -> np.ndarray:
        """states (K, order, S), past actions (K, order−1, A), oldest first → (K, D0)."""
        k = len(states)
        parts = [states[:, ::-1].reshape(k, -1), self._encode(past[:, ::-1]).reshape(k, -1)]
        if past.shape[1] > 1:
            parts.append(self._difference(past[:, :0:-1], past[:, -2::-1]).reshape(k, -1))
        return np.hstack(parts)

    def _candidate_inputs(self, candidates: np.ndarray, last: np.ndarray | None) -> np.ndarray:
        """candidates (K, A), last past action (K or 1, A) or None → (K, D − D0)."""
        parts = [self._encode(candidates)]
        if last is not None:
            parts.append(self._difference(candidates, last))
        return np.hstack(parts)

    def _assemble(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """states (K, order, S), actions (K, order, A), oldest first → α (K, D)."""
        last = actions[:, -2] if self.order > 1 else None
        return np.hstack([self._shared_inputs(states, actions[:, :-1]),
                          self._candidate_inputs(actions[:, -1], last)])

    def _rows(self, episodes: list[Episode]):
        """Training rows of all episodes: α (N, D), s_t (N, S), s_{t+1} (N, S), episode (N,)."""
        n = self.order
        inputs, current, following, groups = [], [], [], []
        for index, e in enumerate(episodes):
            if len(e) < n + 1:
                raise InvalidEpisodeError(
                    f"episode {index} has {len(e)} rows, expected at least order + 1 = {n + 1}")
            if e.actions.shape[1] != self.action_dim or e.state_names != self.state_names:
                raise InvalidEpisodeError(
                    f"episode {index} does not match the predictor's states {self.state_names} "
                    f"and {self.action_dim} action columns")
            t = np.arange(n - 1, len(e) - 1)
            window = t[:, None] + np.arange(-n + 1, 1)[None, :]  # (N_e, order) oldest first
            inputs.append(self._assemble(e.states[window], e.actions[window]))
            current.append(e.states[t])
            following.append(e.states[t + 1])
            groups.append(np.full(len(t), index))
        return (np.vstack(inputs), np.vstack(current), np.vstack(following),
                np.concatenate(groups))

    def _out_of_range(self, inputs: np.ndarray, start: int) -> np.ndarray:
        """(K,) count of features of ``inputs`` (columns ``start``… of α) outside the range."""
        stop = start + inputs.shape[1]
        low, high = self.scaling["input_low"][start:stop], self.scaling["input_high"][start:stop]
        margin = self.range_margin * (high - low) + 1e-9
        return np.count_nonzero((inputs < low - margin) | (inputs > high + margin), axis=1)

    def _finish(self, current: np.ndarray, increments: np.ndarray, counts: np.ndarray,
                warn: bool, return_out_of_range: bool) -> np.ndarray | Prediction:
        states = current + increments * self.scaling["target_std"]
        counts = np.broadcast_to(counts, (len(states),)).astype(int)
        if warn:
            self._warn(counts)
        return Prediction(states, counts) if return_out_of_range else states

    def _warn(self, counts: np.ndarray) -> None:
        if np.any(counts):
            warnings.warn(OutOfRangeWarning(
                f"{self.kind}: {np.count_nonzero(counts)} of {len(counts)} predictions have "
                f"inputs outside the training range (+{self.range_margin:.0%} margin)"),
                stacklevel=3)

    def require_fitted(self) -> None:
        """Raise ``NotFittedError`` unless ``fit`` (or ``load``) has run."""
        if not self.is_fitted:
            raise NotFittedError(f"{self.kind or type(self).__name__} is not fitted; call fit()")

    @staticmethod
    def _as_2d(values: np.ndarray, shape: tuple[int | None, int], name: str) -> np.ndarray:
        array = np.asarray(values, dtype=float)
        if array.ndim == 1 and shape[0] is None:
            array = array[None, :]
        if array.ndim != 2 or array.shape[1] != shape[1] or (
                shape[0] is not None and array.shape[0] != shape[0]):
            expected = ", ".join("K" if s is None else str(s) for s in shape)
            raise ShapeError(f"{name} has shape {array.shape}, expected ({expected})")
        return array
