"""Angle arithmetic shared by every stage (rad)."""

from __future__ import annotations

import numpy as np


def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """``angle`` (any shape, rad) wrapped into [−π, π): the shortest signed difference when
    ``angle`` is a difference of two angles."""
    return np.remainder(np.asarray(angle) + np.pi, 2 * np.pi) - np.pi
