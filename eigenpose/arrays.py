"""Checks shared by every entry point that takes frames: shape, finiteness, frame count."""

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
