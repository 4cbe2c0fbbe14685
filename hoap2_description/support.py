"""Where the robot stands: contact runs of its soles and the centre-of-mass path over them.

A (T,) bool contact mask (one sole in stance or not, frame by frame) is split into its constant
runs (``runs``); runs shorter than a few frames are contact noise (``drop_short_runs``). The
support the centre of mass should keep over is the mean of the soles in stance
(``support_path``), and the horizontal centre-of-mass path whose zero-moment point follows that
support is the linear inverted pendulum's (``com_path``). Both the marker IK (``retarget.ik``)
and the balance filter (``planner.balance``) use them. SI units: m, s, Hz.
"""

from __future__ import annotations

import itertools

import numpy as np

GRAVITY = 9.81
"""m/s², of the linear inverted pendulum."""


def runs(mask: np.ndarray) -> list[tuple[int, int, bool]]:
    """[(start, stop, value)] of the constant stretches of a (T,) bool mask (stop exclusive)."""
    edges = np.flatnonzero(np.diff(mask.astype(np.int8))) + 1
    bounds = np.concatenate([[0], edges, [len(mask)]])
    return [(int(a), int(b), bool(mask[a])) for a, b in itertools.pairwise(bounds)]


def drop_short_runs(mask: np.ndarray, value: bool, min_run: int) -> np.ndarray:
    """A copy of a (T,) bool contact mask with the runs equal to ``value`` shorter than
    ``min_run`` frames flipped; a False (swing) run is flipped only between two True runs."""
    mask = mask.copy()
    for start, stop, run_value in runs(mask):
        # A swing gap only counts as noise between two stance runs, not at the clip's ends.
        bounded = value or (start > 0 and stop < len(mask))
        if run_value == value and stop - start < min_run and bounded:
            mask[start:stop] = not value
    return mask


def support_path(sole_positions: np.ndarray, stance: np.ndarray, rate: float,
                 smoothing: float) -> np.ndarray:
    """(T, 2) x, y the centre of mass should keep over, m: the mean of the soles in stance
    ((T, 2, 3) positions, m; (T, 2) bool stance; ``rate`` Hz), interpolated over frames with no
    foot in stance, then smoothed by a Gaussian of σ = ``smoothing`` s (non-causal, so it
    anticipates each step)."""
    from scipy.ndimage import gaussian_filter1d

    stance = np.asarray(stance, dtype=bool)
    count = stance.sum(axis=1)
    frames = np.arange(len(stance))
    if not count.any():
        centre = sole_positions[:, :, :2].mean(axis=1)
    else:
        mean = (sole_positions[:, :, :2] * stance[:, :, None]).sum(axis=1)[count > 0]
        mean /= count[count > 0, None]
        centre = np.column_stack([np.interp(frames, frames[count > 0], mean[:, i])
                                  for i in range(2)])
    return gaussian_filter1d(centre, max(smoothing * rate, 1e-6), axis=0, mode="nearest")


def com_path(zmp: np.ndarray, rate: float, height: float) -> np.ndarray:
    """(T, 2) centre-of-mass path, m, whose zero-moment point follows the (T, 2) ``zmp`` path, m,
    sampled at ``rate`` Hz (linear inverted pendulum of ``height`` m: c − (height / g) c̈ = zmp,
    c̈ by central differences, with c̈ = 0 at both ends). Holding the CoM itself over the stance
    foot would, at walking speed, swing the ZMP about twice as far out: the sway needed is
    smaller than the support's."""
    from scipy.linalg import solve_banded

    n = len(zmp)
    k = height / GRAVITY * rate**2
    bands = np.zeros((3, n))
    bands[0, 1:] = -k
    bands[1] = 1 + 2 * k
    bands[2, :-1] = -k
    bands[1, [0, -1]] = 1.0
    bands[0, 1] = bands[2, -2] = 0.0
    return solve_banded((1, 1), bands, np.asarray(zmp, dtype=float))
