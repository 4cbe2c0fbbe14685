"""Held-out prediction accuracy of a predictor: one-step (series-parallel) RMS error per state
column, against the "next = current" baseline."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.episode import Episode, as_episodes
from planner.predictor import Predictor


@dataclass(frozen=True)
class AccuracyTable:
    """state_names: S columns.  rms_model, rms_baseline: (S,) RMS error of the one-step
    prediction and of predicting s_{t+1} = s_t, in the state's units (rad/s for the gyro).
    n_predictions: rows compared.  out_of_range: predictions with inputs outside the range."""

    state_names: tuple[str, ...]
    rms_model: np.ndarray
    rms_baseline: np.ndarray
    n_predictions: int
    out_of_range: int

    @property
    def ratio(self) -> np.ndarray:
        """(S,) model RMS / baseline RMS: below 1 means the model beats "next = current"."""
        return self.rms_model / np.maximum(self.rms_baseline, 1e-300)

    def __str__(self) -> str:
        lines = [f"{'state':<16}{'model RMS':>12}{'next=current':>14}{'ratio':>8}"]
        for name, model, base, ratio in zip(self.state_names, self.rms_model,
                                            self.rms_baseline, self.ratio, strict=True):
            lines.append(f"{name:<16}{model:>12.5f}{base:>14.5f}{ratio:>8.3f}")
        lines.append(f"{self.n_predictions} predictions, {self.out_of_range} with inputs out of "
                     "the training range")
        return "\n".join(lines)


def prediction_accuracy(predictor: Predictor,
                        episodes: Sequence[Episode | tuple[np.ndarray, np.ndarray]]
                        ) -> AccuracyTable:
    """One-step accuracy over held-out ``episodes`` (each at least order + 1 rows)."""
    errors, baseline, flagged = [], [], 0
    order = predictor.order
    for episode in as_episodes(episodes):
        prediction = predictor.one_step(episode)
        actual = episode.states[order:]
        errors.append(prediction.states - actual)
        baseline.append(episode.states[order - 1:-1] - actual)
        flagged += int(np.count_nonzero(prediction.out_of_range))
    errors, baseline = np.vstack(errors), np.vstack(baseline)
    return AccuracyTable(predictor.state_names, np.sqrt(np.mean(errors**2, axis=0)),
                         np.sqrt(np.mean(baseline**2, axis=0)), len(errors), flagged)
