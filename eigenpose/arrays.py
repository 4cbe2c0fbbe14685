"""Shared by every entry point that takes frames: checks (shape, finiteness, frame count) and the
per-column normalisation of thesis eq 3.3–3.6."""

from __future__ import annotations

import numpy as np

from eigenpose.exceptions import InsufficientDataError, NonFiniteDataError


def frames_matrix(data, what: str, columns: int | None = None, min_rows: int = 1) -> np.ndarray:
    """``data`` as a float (N, columns) array, or a typed error naming ``what``.

    A 1-D input is one frame. NaN/inf raise ``NonFiniteDataError`` naming the first bad entry.
    """
    array = np.asarray(data, dtype=float)
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2:
        raise InsufficientDataError(f"{what} has shape {array.shape}, expected (N, columns)")
    if columns is not None and array.shape[1] != columns:
        raise InsufficientDataError(
            f"{what} has {array.shape[1]} columns, expected {columns}")
    if len(array) < min_rows:
        raise InsufficientDataError(f"{what} has {len(array)} rows, need at least {min_rows}")
    if not np.all(np.isfinite(array)):
        row, col = np.argwhere(~np.isfinite(array))[0]
        raise NonFiniteDataError(f"{what} is not finite at row {row}, column {col}")
    return array


# A column whose σ is below this (rad) is treated as not moving: far below any servo's resolution.
STILL_STD = 1e-9


def standardise(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Normalise each column of (N, D) ``x`` to zero mean and unit population σ (eq 3.3–3.6).

    Returns (q (N, K) of the K moving columns, mean (D,), σ (D,), moving (D,) bool).
    """
    mean, std = x.mean(axis=0), x.std(axis=0)
    moving = std > STILL_STD
    return (x[:, moving] - mean[moving]) / std[moving], mean, std, moving
