"""Stance detection: when a foot carries the body, decided from the mocap data alone.

A foot is in stance while its targets are *low* (their mean height above their own lowest level
over the clip is under ``height``, so marker heights above the sole do not matter) and *slow*
(horizontal speed under ``speed``). Runs shorter than ``min_duration`` are treated as noise
(``hoap2_description.support.drop_short_runs``): short swing gaps inside a stance are filled,
then short stance blips are removed. All quantities are at robot scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hoap2_description.support import drop_short_runs

LOW_PERCENTILE = 5.0  # a target's "floor level": robust to a few bad samples below the floor


@dataclass(frozen=True)
class StanceThresholds:
    """height: m above a target's own floor level; speed: m/s horizontal; min_duration: s."""

    height: float = 0.012
    speed: float = 0.15
    min_duration: float = 0.05


def detect_stance(positions: np.ndarray, valid: np.ndarray, rate: float,
                  thresholds: StanceThresholds | None = None) -> np.ndarray:
    """(T,) bool stance mask of one foot.

    positions: (T, n, 3) robot-scale positions of the n targets on that foot, m.
    valid: (T, n) bool, False where a target is missing.
    rate: frames per second, Hz.
    A frame where none of the foot's targets is valid is not stance.
    """
    thresholds = thresholds or StanceThresholds()
    positions = np.asarray(positions, dtype=float)
    valid = np.asarray(valid, dtype=bool)
    n_frames = len(positions)
    if positions.shape[1] == 0 or n_frames == 0:
        return np.zeros(n_frames, dtype=bool)
    z = np.where(valid, positions[..., 2], np.nan)
    with np.errstate(invalid="ignore"):
        height = _nanmean_rows(z - _floor_levels(z, valid))
        speed = _nanmean_rows(_horizontal_speed(positions, valid, rate))
        stance = (height < thresholds.height) & (speed < thresholds.speed)
    min_run = max(1, round(thresholds.min_duration * rate))
    stance = drop_short_runs(stance, value=False, min_run=min_run)
    return drop_short_runs(stance, value=True, min_run=min_run)


def _horizontal_speed(positions: np.ndarray, valid: np.ndarray, rate: float) -> np.ndarray:
    """(T, n) central-difference horizontal speed, m/s; NaN where a neighbour is missing."""
    xy = np.where(valid[..., None], positions[..., :2], np.nan)
    speed = np.full(valid.shape, np.nan)
    if len(xy) < 2:
        return speed
    step = np.linalg.norm(np.diff(xy, axis=0), axis=-1) * rate  # (T-1, n)
    # A frame's speed is the mean of its two one-sided differences (either if one is missing).
    both = np.stack([np.vstack([step[:1], step]), np.vstack([step, step[-1:]])])
    counts = np.sum(np.isfinite(both), axis=0)
    total = np.nansum(both, axis=0)
    np.divide(total, counts, out=speed, where=counts > 0)
    return speed


def _floor_levels(z: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(n,) each target's low level over the clip, m (NaN for a target never seen)."""
    seen = valid.any(axis=0)
    levels = np.full(z.shape[1], np.nan)
    levels[seen] = np.nanpercentile(z[:, seen], LOW_PERCENTILE, axis=0)
    return levels


def _nanmean_rows(values: np.ndarray) -> np.ndarray:
    counts = np.sum(np.isfinite(values), axis=1)
    out = np.full(len(values), np.nan)
    np.divide(np.nansum(values, axis=1), counts, out=out, where=counts > 0)
    return out
